// Sparse keys for a bake (fit_bake_keys): on typical motions (path following along an arc and the
// recorded pen strokes, bouncing and rolling included) through fixed and moving cameras, the keys'
// curves, evaluated as Blender does (Hermite = ALIGNED handles at a third) and put through forward
// kinematics, keep every joint within the tolerance of the dense solution on screen, with at
// least 4x fewer keys than frames on smooth motions.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "test_util.hpp"

namespace sts {
namespace {

using test::transform_point;

// Eight bones along +Y, rolls and a little depth wobble; the camera on +X looking down -X.
ChainRest eight_bones() {
  Points3 joints(9, 3);
  for (int j = 0; j <= 8; ++j) joints.row(j) << 0.1 * std::sin(j), 0.35 * j, 0.05 * j * j / 8.0;
  return test::make_chain(joints, {0.3, -1.1, 2.2, 0.0, 0.5, -0.4, 1.0, 2.9});
}

// What the dense solve would show, from the keys: the largest screen drift over the line's length.
double independent_max_drift(const BakeResult& dense, const SparseBakeKeys& keys, const ChainRest& chain,
                             const BakeInput& in) {
  const int n = chain.bone_count();
  const auto frames = static_cast<int>(in.rig.cameras.size());
  const Channels curves = evaluate_hermite(keys.fit.keys, frames);
  double worst = 0.0;
  for (int f = 0; f < frames; ++f) {
    std::vector<Vec3> loc(static_cast<size_t>(n)), scale(static_cast<size_t>(n));
    std::vector<Quat> rot(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<size_t>(i);
      const auto row = curves.row(f);
      rot[k] = Quat(row(10 * i), row(10 * i + 1), row(10 * i + 2), row(10 * i + 3));
      scale[k] = Vec3(row(10 * i + 4), row(10 * i + 5), row(10 * i + 6));
      loc[k] = Vec3(row(10 * i + 7), row(10 * i + 8), row(10 * i + 9));
    }
    std::vector<Mat4> pose;
    Points3 joints;
    forward_kinematics(chain, loc, rot, scale, &pose, &joints);
    const Camera& cam = in.rig.cameras[static_cast<size_t>(f)];
    double length = 0.0, drift = 0.0;
    for (Eigen::Index j = 0; j < joints.rows(); ++j) {
      const Vec2 want = cam.project_vp(transform_point(in.rig.world_from_armature, dense.joints_as.block<1, 3>(f, 3 * j).transpose()));
      const Vec2 got = cam.project_vp(transform_point(in.rig.world_from_armature, joints.row(j).transpose()));
      drift = std::max(drift, (got - want).norm());
      if (j > 0) {
        length += (want - cam.project_vp(transform_point(in.rig.world_from_armature,
                                                         dense.joints_as.block<1, 3>(f, 3 * (j - 1)).transpose())))
                      .norm();
      }
    }
    worst = std::max(worst, drift / length);
  }
  return worst;
}

struct SparseCase {
  std::string stroke;  // a recorded stroke, or "arc"
  bool moving_camera;
};

class SparseBake : public ::testing::TestWithParam<SparseCase> {};

TEST_P(SparseBake, WithinToleranceWithFourTimesFewerKeys) {
  const SparseCase c = GetParam();
  BakeInput in;
  if (c.stroke == "arc") {
    const int m = 200;
    test::curve_of(in).stroke_ws.resize(m, 3);
    for (int j = 0; j < m; ++j) {
      const double a = std::numbers::pi * (1.0 - double(j) / (m - 1));
      test::curve_of(in).stroke_ws.row(j) << 0.0, 12.0 * std::cos(a), 8.0 * std::sin(a);
    }
  } else {
    const test::RecordedStroke s = test::load_stroke(c.stroke);
    test::curve_of(in).stroke_ws = s.position * 0.6;  // a stroke about four times the body's length
    test::curve_of(in).delta_time = s.delta_time;
  }
  in.rig.chain = eight_bones();
  const int frames = 250;
  for (int f = 0; f < frames; ++f) {
    const double t = double(f) / (frames - 1);
    const Vec3 eye = c.moving_camera ? Vec3(40.0, 3.0 * t, 2.0 - 4.0 * t) : Vec3(40.0, 0.0, 0.0);
    in.rig.cameras.push_back(test::look_at(eye, Vec3(0.0, 0.0, 2.0), Vec3::UnitZ(), false));
  }
  const BakeResult dense = bake(in);
  for (const double tolerance : {0.01, 0.002, 0.0005}) {
    SCOPED_TRACE(::testing::Message() << "tolerance " << tolerance);
    const SparseBakeKeys keys = fit_bake_keys(dense, in.rig, tolerance);
    const auto k = static_cast<int>(keys.fit.keys.frames.size());
    EXPECT_LE(keys.fit.max_error, tolerance);
    EXPECT_LE(independent_max_drift(dense, keys, in.rig.chain, in), tolerance * (1.0 + 1e-9));
    if (tolerance == 0.002) {
      EXPECT_LE(4 * k, frames) << k << " keys for " << frames << " frames";
    }
    EXPECT_EQ(keys.fit.keys.frames.front(), 0);
    EXPECT_EQ(keys.fit.keys.frames.back(), frames - 1);
  }
}

INSTANTIATE_TEST_SUITE_P(Strokes, SparseBake,
                         // Key frames of 250 at 0.01 / 0.002 / 0.0005, measured: arc 17/17/17 both,
                         // arc_steady 17/30/56, arc_bursty (moving) 17/17/26, hops2_steady 26/43/69,
                         // hops2_bursty (moving) 28/43/65, loops2_steady 30/57/112 (moving 30/56/111),
                         // loops2_bursty 34/55/104; the limit at 0.002 is 62.
                         ::testing::Values(SparseCase{"arc", false}, SparseCase{"arc", true},
                                           SparseCase{"arc_steady", false}, SparseCase{"arc_bursty", true},
                                           SparseCase{"hops2_steady", false}, SparseCase{"hops2_bursty", true},
                                           SparseCase{"loops2_steady", false}, SparseCase{"loops2_steady", true},
                                           SparseCase{"loops2_bursty", false}),
                         [](const ::testing::TestParamInfo<SparseCase>& info) {
                           return info.param.stroke + (info.param.moving_camera ? "Moving" : "Fixed");
                         });

TEST(SparseBake, ToleranceZeroReproducesEveryFrame) {
  BakeInput in;
  test::curve_of(in).stroke_ws.resize(30, 3);
  for (int j = 0; j < 30; ++j) test::curve_of(in).stroke_ws.row(j) << 0.0, 0.5 * j, std::sin(0.3 * j);
  in.rig.chain = eight_bones();
  in.rig.cameras.assign(20, test::look_at(Vec3(40.0, 0.0, 0.0), Vec3(0.0, 5.0, 0.0), Vec3::UnitZ(), true));
  const BakeResult dense = bake(in);
  const SparseBakeKeys keys = fit_bake_keys(dense, in.rig, 0.0);
  // Every frame is a key, unless the curve between two keys is exact there anyway.
  EXPECT_GE(keys.fit.keys.frames.size(), 14u);
  EXPECT_LE(keys.fit.max_error, 1e-12);
}

}  // namespace
}  // namespace sts
