// Benchmark: evaluating a DLOA over a shot, from one run, printed as figures and ratios (not a
// timed test: the machine is shared and noisy, so nothing here fails on time).
//
//   dloa_bench [repeats]
//
// The DLOA: a space-time curve with a run of hops and a loop (path following underneath, the hops'
// contact key lines blended in, trajectory corrections), evaluated at every frame through 64
// samples along the line, as a bake does. Prints the best time of `repeats` runs of 1,000 frames
// at 64 samples against the goal (2 ms on one core), and how the cost grows with frames and
// samples (ratios near 2 mean linear).
#include "spacetime_sketch/space_time_curve.hpp"

#include "bench_util.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

namespace {

using namespace sts;

Polyline2 stroke_with_hops_and_a_loop() {
  std::vector<Vec2> pts;
  for (int j = 0; j < 100; ++j) pts.emplace_back(-20.0 + 10.0 * j / 100.0, 0.0);
  for (int j = 0; j <= 120; ++j) {
    const double x = double(j % 40) / 40.0;
    pts.emplace_back(-10.0 + 4.0 * (j / 40 + x), 3.0 * 4.0 * x * (1.0 - x));
  }
  for (int j = 0; j < 300; ++j) {
    const double a = 2.0 * std::numbers::pi * j / 300.0;
    pts.emplace_back(2.0 + 2.0 * std::sin(a) + j / 150.0, 2.0 * (1.0 - std::cos(a)));
  }
  for (int j = 0; j < 100; ++j) pts.emplace_back(6.0 + 10.0 * j / 100.0, 0.0);
  Points2 p(static_cast<Eigen::Index>(pts.size()), 2);
  for (size_t j = 0; j < pts.size(); ++j) p.row(static_cast<Eigen::Index>(j)) = pts[j].transpose();
  return Polyline2(p, Eigen::VectorXd::LinSpaced(p.rows(), 0.0, 1.0));
}

// Best wall time (ms) of `repeats` evaluations of the whole shot; checksum keeps the work alive.
double best_ms(const Dloa& dloa, int frames, int samples, int repeats, double* checksum) {
  const Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(samples, 0.0, 1.0);
  return bench::best_ms(repeats, [&] {
    for (int f = 0; f < frames; ++f) {
      const PolarLine line = dloa.at(double(f) / (frames - 1), s);
      *checksum += line.root.x() + line.angle(samples / 2);
    }
  });
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 15;
  const SpaceTimeCurve curve = build_space_time_curve(stroke_with_hops_and_a_loop(), 0.04);
  int bounce = 0, roll = 0;
  for (const TimedPart& p : curve.parts) {
    bounce += p.behavior == Behavior::kBounce;
    roll += p.behavior == Behavior::kRoll;
  }
  double checksum = 0.0;
  const double base = best_ms(*curve.dloa, 1000, 64, repeats, &checksum);
  const double twice_frames = best_ms(*curve.dloa, 2000, 64, repeats, &checksum);
  const double twice_samples = best_ms(*curve.dloa, 1000, 128, repeats, &checksum);
  std::printf("DLOA: %zu parts (%d bounce, %d roll), %zu contacts\n", curve.parts.size(), bounce, roll,
              curve.contacts.size());
  std::printf("1000 frames x 64 samples: %.3f ms (goal 2 ms: %.2fx the goal)\n", base, base / 2.0);
  std::printf("2000 frames x 64 samples: %.3f ms (ratio to 1000 x 64: %.2f, linear = 2)\n", twice_frames,
              twice_frames / base);
  std::printf("1000 frames x 128 samples: %.3f ms (ratio to 1000 x 64: %.2f, linear = 2)\n", twice_samples,
              twice_samples / base);
  std::printf("(best of %d runs; checksum %.3g)\n", repeats, checksum);
  return 0;
}
