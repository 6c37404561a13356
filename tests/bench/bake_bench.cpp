// Benchmark: the core of a bake (Bake: timing, DLOA, the solve of every frame), for
// a 32-bone chain over 250 frames, as the Blender benchmark's end-to-end bake runs it; the same
// curve with five over-sketched keys against it alone (interleaved); and the sparse key fit on
// top. From one run, printed as figures and ratios (never a timed test).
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

// The same motion with an over-sketch layer of `count` keys spread evenly over the range (at
// t = k / (count + 1)), each interval up to its neighbours (the default): every key is the base's
// line at its time with a bump across it (a fifth of the line's length at its middle), drawn as
// 40 points in the camera's plane at the stroke's depth.
BakeInput with_keys(BakeInput in, int count) {
  const Bake base(in);
  const Camera& cam = in.rig.cameras[0];
  const int points = 40;
  const Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(points, 0.0, 1.0);
  SketchLayer layer;
  for (int k = 1; k <= count; ++k) {
    SketchedKey key;
    key.t = double(k) / (count + 1);
    const Points2 line = base.line_at(key.t, s);
    double length = 0.0;
    for (Eigen::Index j = 0; j + 1 < line.rows(); ++j) length += (line.row(j + 1) - line.row(j)).norm();
    const Vec2 chord = (line.row(points - 1) - line.row(0)).transpose();
    const Vec2 across = Vec2(-chord.y(), chord.x()).normalized();
    key.points_ws.resize(points, 3);
    for (int j = 0; j < points; ++j) {
      const Vec2 p = line.row(j).transpose() + (0.2 * length * std::sin(std::numbers::pi * s(j))) * across;
      key.points_ws.row(j) = cam.unproject_ws(p, cam.depth(std::get<CurveBase>(in.base).stroke_ws.row(0).transpose())).transpose();
    }
    key.camera = cam;
    layer.keys.push_back(std::move(key));
  }
  in.layers.push_back(std::move(layer));
  return in;
}

// The same motion refined (issue 13, point 7, secondary lines aside): a wave layer (a sine of
// three periods, three body lengths long, drawn in the camera's plane) and a twist layer of two
// cans (from 0 at the line's start at t = 0 to 90 degrees at its end at t = 1).
BakeInput with_wave_and_twist(BakeInput in) {
  const Camera& cam = in.rig.cameras[0];
  const Points3& stroke = std::get<CurveBase>(in.base).stroke_ws;
  const double depth = cam.depth(stroke.row(0).transpose());
  double body = 0.0;
  const Points3 joints = in.rig.chain.joints_as();
  for (Eigen::Index j = 1; j < joints.rows(); ++j) body += (joints.row(j) - joints.row(j - 1)).norm();
  WaveLayer wave;
  const int points = 300;
  wave.points_ws.resize(points, 3);
  for (int j = 0; j < points; ++j) {
    const double x = 3.0 * body * j / (points - 1);
    const Vec2 p(x, 0.1 * body * std::sin(2.0 * std::numbers::pi * 3.0 * j / (points - 1)));
    wave.points_ws.row(j) = cam.unproject_ws(p, depth).transpose();
  }
  wave.camera = cam;
  wave.cycles = 2.0;
  in.layers.push_back(std::move(wave));
  in.layers.push_back(TwistLayer{{{0.0, 0.0, 0.0}, {1.0, 1.0, 0.5 * std::numbers::pi}}});
  return in;
}

// The looping secondary line of issue 13, point 7: a 16-bone chain (a wing) hanging off the main
// line's middle, driven by three key lines over a period of 20 frames that repeat over the range,
// drawn relative to its parent (carried), which flies along with the main line (one pose per frame:
// the parent moved along the stroke's chord and turned a little).
BakeInput secondary_line(const BakeInput& main) {
  BakeInput in;
  const int bones = 16, frames = static_cast<int>(main.rig.cameras.size());
  const double seg = 4.0 / bones;
  for (int i = 0; i < bones; ++i) {
    Mat4 rest = Mat4::Identity();
    rest(2, 3) = seg * i;  // up +Z from the main line's middle (a bone along +Z: turned from +Y about X)
    rest.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.5 * std::numbers::pi, Vec3::UnitX()).toRotationMatrix();
    rest(1, 3) = 4.0;
    in.rig.chain.rest_as.push_back(rest);
    in.rig.chain.length.push_back(seg);
    in.rig.chain.inherit_scale.push_back(i == 0 ? InheritScale::kFull : InheritScale::kNone);
    in.rig.chain.connected.push_back(i > 0);
  }
  in.rig.cameras = main.rig.cameras;
  for (int f = 0; f < frames; ++f) {
    const double t = double(f) / (frames - 1);
    Mat4 pose = Mat4::Identity();
    pose.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3 * std::sin(2.0 * std::numbers::pi * t), Vec3::UnitX()).toRotationMatrix();
    pose(1, 3) = -20.0 + 40.0 * t;
    in.rig.root_parent_pose_per_frame.push_back(pose);
  }
  const Camera& cam = main.rig.cameras[0];
  KeyLinesBase keyed;
  const double period = 20.0 / (frames - 1);
  for (int k = 0; k < 3; ++k) {
    KeyLineWs key;
    key.t = period * k / 3.0;
    key.camera = cam;
    key.points_ws.resize(30, 3);
    const double flap = (k - 1) * 0.6;
    for (int j = 0; j < 30; ++j) {
      const double u = 4.0 * j / 29.0;
      key.points_ws.row(j) << 0.0, -20.0 + 4.0 + u * std::sin(flap), u * std::cos(flap);
    }
    keyed.keys.push_back(std::move(key));
  }
  keyed.period = period;
  keyed.carried = true;
  in.base = std::move(keyed);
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
  // Over-sketching: the base alone and with five keys, interleaved (each round bakes both in
  // turn, so the machine's drifting load weighs on both alike), best of the rounds; on one
  // thread too (a background bake in Blender leaves the other to the add-on).
  const BakeInput keyed = with_keys(in, 5);
  const BakeInput refined = with_wave_and_twist(in);
  BakeInput wave_only = refined, twist_only = refined;
  wave_only.layers.pop_back();
  twist_only.layers.erase(twist_only.layers.begin());
  const BakeInput wing = secondary_line(in);
  struct Pair {
    double alone = 1e300, with_five = 1e300, refined = 1e300, wave = 1e300, twist = 1e300, wing = 1e300;
  } all_threads, single, first_step;
  for (int r = 0; r < repeats; ++r) {
    for (Pair* pair : {&all_threads, &single}) {
      set_max_threads(pair == &single ? 1 : 0);
      pair->alone = std::min(pair->alone, bench::best_ms(1, [&] { checksum += bake(in).channels(125, 0); }));
      pair->with_five = std::min(pair->with_five, bench::best_ms(1, [&] { checksum += bake(keyed).channels(125, 0); }));
      pair->refined = std::min(pair->refined, bench::best_ms(1, [&] { checksum += bake(refined).channels(125, 0); }));
      pair->wave = std::min(pair->wave, bench::best_ms(1, [&] { checksum += bake(wave_only).channels(125, 0); }));
      pair->twist = std::min(pair->twist, bench::best_ms(1, [&] { checksum += bake(twist_only).channels(125, 0); }));
      pair->wing = std::min(pair->wing, bench::best_ms(1, [&] { checksum += bake(wing).channels(125, 0); }));
      if (std::getenv("WINGEXP")) {
        BakeInput a = wing; std::get<KeyLinesBase>(a.base).carried = false;
        BakeInput b = a; b.rig.root_parent_pose_per_frame.clear();
        BakeInput c = b; std::get<KeyLinesBase>(c.base).period = 0.0;
        std::printf("wing %.3f, uncarried %.3f, still parent %.3f, no loop %.3f\n", bench::best_ms(3, [&] { checksum += bake(wing).channels(125, 0); }),
          bench::best_ms(3, [&] { checksum += bake(a).channels(125, 0); }), bench::best_ms(3, [&] { checksum += bake(b).channels(125, 0); }),
          bench::best_ms(3, [&] { checksum += bake(c).channels(125, 0); }));
      }
    }
    first_step.alone = std::min(first_step.alone, bench::best_ms(1, [&] { checksum += Bake(in).input().layers.size(); }));
    first_step.with_five =
        std::min(first_step.with_five, bench::best_ms(1, [&] { checksum += Bake(keyed).input().layers.size(); }));
  }
  set_max_threads(0);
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
  std::printf("over-sketching, interleaved (best of %d rounds): the base alone %.2f ms, with five over-sketched keys "
              "%.2f ms: %.2fx (goal for the whole re-bake in Blender: at most 1.3x)\n",
              repeats, all_threads.alone, all_threads.with_five, all_threads.with_five / all_threads.alone);
  std::printf("  on one thread: %.2f ms and %.2f ms: %.2fx; the first step: %.3f ms and %.3f ms\n", single.alone,
              single.with_five, single.with_five / single.alone, first_step.alone, first_step.with_five);
  std::printf("refined (a wave and a twist of two cans), interleaved: the base alone %.2f ms, refined %.2f ms: %.2fx "
              "(issue 13's goal for curve, wave, cans and a looping secondary line: at most 2x); on one thread "
              "%.2fx\n",
              all_threads.alone, all_threads.refined, all_threads.refined / all_threads.alone,
              single.refined / single.alone);
  std::printf("  the wave alone %.2fx, the twist alone %.2fx\n", all_threads.wave / all_threads.alone,
              all_threads.twist / all_threads.alone);
  std::printf("  with the looping secondary line (16 bones, carried key lines; baked after the motion, as the "
              "add-on does): %.2f ms more, the whole %.2fx the curve alone (goal: at most 2x); on one thread %.2fx\n",
              all_threads.wing, (all_threads.refined + all_threads.wing) / all_threads.alone,
              (single.refined + single.wing) / single.alone);
  // The stack's evaluation (no solve) over frames x samples: linear in both.
  const Bake stack(refined);
  auto evaluate_ms = [&](int frames, int samples) {
    const Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(samples, 0.0, 1.0);
    return bench::best_ms(repeats, [&] {
      for (int f = 0; f < frames; ++f) checksum += stack.line_at(double(f) / (frames - 1), s)(samples / 2, 0);
    });
  };
  const double eval_base = evaluate_ms(250, 64);
  std::printf("the refined stack evaluated (curve, wave, twist) over 250 frames x 64 samples: %.2f ms; ratio for "
              "twice the frames: %.2f, twice the samples: %.2f (2 = linear)\n",
              eval_base, evaluate_ms(500, 64) / eval_base, evaluate_ms(250, 128) / eval_base);
  return std::isfinite(checksum) ? 0 : 1;
}
