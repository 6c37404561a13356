// Benchmark: fitting sparse Bézier keys (key_fit.hpp) to a bake's dense channels, from one run,
// printed as figures and ratios (not a timed test: the machine is shared and noisy, so nothing here
// fails on time).
//
//   key_fit_bench [repeats]
//
// The channels: 250 frames of a 32-bone chain with 10 channels per bone (quaternion, scale,
// location), 320 F-curves sharing one set of keys. A smooth motion (a travelling wave along the
// chain) and a bouncing one (the same with |sin| contacts, kinks every 50 frames). Two error
// callbacks: the plain channel-space max |error|, and a planar forward kinematics of the chain (one
// angle per bone from its quaternion's x, joints accumulated from the root) measuring the largest
// joint distance over the chain's length, as the bake's screen-space error does. Prints the best
// time of `repeats` fits against the goal (10 ms), the keys written against one per frame, how
// often the callback ran and over how many frames, and how the cost grows with frames and channels
// (ratios near 2 mean linear).
#include "spacetime_sketch/key_fit.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

namespace {

using namespace sts;

constexpr int kChannelsPerBone = 10;

Channels chain_motion(int frames, int bones, bool bouncing) {
  Channels d(frames, bones * kChannelsPerBone);
  for (int f = 0; f < frames; ++f) {
    const double t = f / 24.0;
    const double hop = bouncing ? std::abs(std::sin(std::numbers::pi * f / 50.0)) : std::sin(std::numbers::pi * f / 50.0);
    for (int b = 0; b < bones; ++b) {
      const double angle = 0.3 * std::sin(2.0 * t - 0.25 * b) + 0.1 * hop;
      double* row = d.row(f).data() + b * kChannelsPerBone;
      row[0] = std::cos(angle / 2.0);  // quaternion w x y z about one axis
      row[1] = std::sin(angle / 2.0);
      row[2] = 0.02 * std::sin(t + 0.1 * b);
      row[3] = 0.0;
      const double stretch = 1.0 + 0.05 * std::sin(3.0 * t - 0.2 * b);
      row[4] = 1.0 / std::sqrt(stretch);  // scale, volume preserving
      row[5] = stretch;
      row[6] = 1.0 / std::sqrt(stretch);
      row[7] = b == 0 ? 2.0 * t : 0.0;  // the root's location
      row[8] = b == 0 ? 0.5 * hop : 0.0;
      row[9] = 0.0;
    }
  }
  return d;
}

// Joints of a planar chain with one angle per bone (2 asin of the quaternion's x) and the bone's
// stretch as its length.
void planar_joints(const double* row, int bones, double* x, double* y) {
  double angle = 0.0, px = row[7], py = row[8];
  for (int b = 0; b < bones; ++b) {
    const double* bone = row + b * kChannelsPerBone;
    angle += 2.0 * std::asin(std::clamp(bone[1], -1.0, 1.0));
    px += 0.1 * bone[5] * std::cos(angle);
    py += 0.1 * bone[5] * std::sin(angle);
    x[b] = px;
    y[b] = py;
  }
}

KeyFitError planar_fk_error(const Channels& dense, int bones) {
  return [&dense, bones](int first, const Eigen::Ref<const Channels>& block) {
    Eigen::VectorXd e(block.rows());
    std::vector<double> wx(bones), wy(bones), gx(bones), gy(bones);
    for (Eigen::Index j = 0; j < block.rows(); ++j) {
      planar_joints(dense.row(first + j).data(), bones, wx.data(), wy.data());
      planar_joints(block.row(j).data(), bones, gx.data(), gy.data());
      double worst = 0.0;
      for (int b = 0; b < bones; ++b) worst = std::max(worst, std::hypot(wx[b] - gx[b], wy[b] - gy[b]));
      e(j) = worst / (0.1 * bones);
    }
    return e;
  };
}

struct Run {
  double ms = 1e300;
  KeyFitResult result;
};

Run best_of(const Channels& dense, const KeyFitError& error, double tolerance, int repeats) {
  Run run;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    KeyFitResult result = fit_keys(dense, error, tolerance);
    const std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
    if (took.count() < run.ms) {
      run.ms = took.count();
      run.result = std::move(result);
    }
  }
  return run;
}

void report(const char* what, const Channels& dense, const Run& run, double tolerance) {
  const double frames = static_cast<double>(dense.rows());
  const double keys = static_cast<double>(run.result.keys.frames.size());
  std::printf("%-34s %7.3f ms (%.2fx the 10 ms goal), %3.0f keys (%.1fx fewer than %g frames), max error %.2g "
              "(tolerance %g), %d callbacks over %.2fx the frames\n",
              what, run.ms, run.ms / 10.0, keys, frames / keys, frames, run.result.max_error, tolerance,
              run.result.error_calls, run.result.error_frames / frames);
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 15;
  const double tolerance = 1e-3;
  std::printf("250 frames x 32 bones x %d channels, tolerance %g, best of %d runs\n", kChannelsPerBone, tolerance, repeats);

  const Channels smooth = chain_motion(250, 32, false);
  const Channels bouncing = chain_motion(250, 32, true);
  const Run smooth_plain = best_of(smooth, channel_max_abs_error(smooth), tolerance, repeats);
  const Run smooth_fk = best_of(smooth, planar_fk_error(smooth, 32), tolerance, repeats);
  const Run bounce_plain = best_of(bouncing, channel_max_abs_error(bouncing), tolerance, repeats);
  const Run bounce_fk = best_of(bouncing, planar_fk_error(bouncing, 32), tolerance, repeats);
  report("smooth, channel error:", smooth, smooth_plain, tolerance);
  report("smooth, planar FK error:", smooth, smooth_fk, tolerance);
  report("bouncing, channel error:", bouncing, bounce_plain, tolerance);
  report("bouncing, planar FK error:", bouncing, bounce_fk, tolerance);

  // The cost of the callback alone: one planar FK error over every frame, as a dense check costs.
  const KeyFitError fk = planar_fk_error(smooth, 32);
  double once = 1e300, checksum = 0.0;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    checksum += fk(0, smooth).sum();
    const std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
    once = std::min(once, took.count());
  }
  std::printf("one planar FK error over all 250 frames: %.3f ms (the smooth FK fit costs %.1fx that)\n", once,
              smooth_fk.ms / once);

  const Channels long_shot = chain_motion(500, 32, false);
  const Channels wide = chain_motion(250, 64, false);
  const Run twice_frames = best_of(long_shot, channel_max_abs_error(long_shot), tolerance, repeats);
  const Run twice_channels = best_of(wide, channel_max_abs_error(wide), tolerance, repeats);
  std::printf("500 frames x 320 channels: %.3f ms (ratio to 250 x 320: %.2f, linear = 2), %zu keys\n", twice_frames.ms,
              twice_frames.ms / smooth_plain.ms, twice_frames.result.keys.frames.size());
  std::printf("250 frames x 640 channels: %.3f ms (ratio to 250 x 320: %.2f, linear = 2), %zu keys\n", twice_channels.ms,
              twice_channels.ms / smooth_plain.ms, twice_channels.result.keys.frames.size());
  std::printf("(checksum %.3g)\n", checksum);
  return 0;
}
