// Benchmark: the core of a bake (Bake: timing, DLOA, the solve of every frame), for
// a 32-bone chain over 250 frames, as the Blender benchmark's end-to-end bake runs it; and the
// sparse key fit on top. From one run, printed as figures and ratios (never a timed test).
//
//   bake_bench [repeats]
#include "spacetime_sketch/bake.hpp"

#include "bench_util.hpp"
#include "spacetime_sketch/parallel.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

namespace {

using namespace sts;

BakeInput make_input(int bones, int frames) {
  BakeInput in;
  const int m = 300;
  std::get<CurveBase>(in.base).stroke_ws.resize(m, 3);
  for (int j = 0; j < m; ++j) {
    const double x = double(j) / (m - 1);
    std::get<CurveBase>(in.base).stroke_ws.row(j) << 0.0, -20.0 + 40.0 * x, 4.0 * std::sin(3.0 * std::numbers::pi * x);
  }
  const double seg = 8.0 / bones;
  for (int i = 0; i < bones; ++i) {
    Mat4 rest = Mat4::Identity();
    rest(1, 3) = seg * i;  // along +Y (matrix_local of a bone along +Y is identity)
    in.rig.chain.rest_as.push_back(rest);
    in.rig.chain.length.push_back(seg);
    in.rig.chain.inherit_scale.push_back(i == 0 ? InheritScale::kFull : InheritScale::kNone);
  }
  Camera cam;
  cam.orthographic = true;
  cam.world_from_camera << 0, 0, 1, 30, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1;
  in.rig.cameras.assign(static_cast<size_t>(frames), cam);
  std::get<CurveBase>(in.base).behavior = BehaviorChoice::kPath;
  return in;
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 15;
  double checksum = 0.0;
  auto bake_ms = [&](int bones, int frames) {
    const BakeInput in = make_input(bones, frames);
    return bench::best_ms(repeats, [&] { checksum += bake(in).channels(frames / 2, 0); });
  };
  set_max_threads(1);
  const double one_thread = bake_ms(32, 250);
  set_max_threads(0);
  const int threads = max_threads();
  const double base = bake_ms(32, 250);
  const double twice_frames = bake_ms(32, 500);
  const double twice_bones = bake_ms(64, 250);
  const BakeInput in = make_input(32, 250);
  // The first step alone (Bake's constructor: checks, timing, features, the line, the DLOA):
  // what a caller waits for before the frames are solved in the background.
  const double prepare = bench::best_ms(repeats, [&] { checksum += Bake(in).input().rig.cameras.size(); });
  const BakeResult dense = bake(in);
  int keys = 0, error_frames = 0;
  const double sparse = bench::best_ms(repeats, [&] {
    const SparseBakeKeys k = fit_bake_keys(dense, in.rig, 0.002);
    keys = static_cast<int>(k.fit.keys.frames.size());
    error_frames = k.fit.error_frames;
  });
  std::printf("core bake, 32 bones x 250 frames: %.2f ms (best of %d); %.2f us per bone-frame\n", base, repeats,
              1000.0 * base / (32 * 250));
  std::printf("  on one thread: %.2f ms; on up to %d threads the bake takes %.2f of that\n", one_thread,
              threads, base / one_thread);
  std::printf("  of which the first step (check the input, timing, features, line, DLOA): %.3f ms\n", prepare);
  std::printf("  ratio for twice the frames: %.2f, twice the bones: %.2f (2 = linear)\n", twice_frames / base,
              twice_bones / base);
  std::printf("sparse key fit on top (tolerance 0.002): %.2f ms, %d key frames of 250 (%.1fx fewer); the error "
              "was measured on %d frames (%.2f us each)\n",
              sparse, keys, 250.0 / keys, error_frames, 1000.0 * sparse / error_frames);
  return std::isfinite(checksum) ? 0 : 1;
}
