// The path-following bake (bake.hpp): straight, arc and recorded strokes driving a 3-bone chain
// through orthographic (fixed and moving) and perspective cameras. Checks the body's placement at
// the first and last frames, that every joint lands on its target at every frame (also through
// Blender's pose rebuilt from the baked channels), quaternion continuity, finiteness, and errors.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "test_util.hpp"

namespace sts {
namespace {

using test::affine;
using test::near_vec;
using test::transform_point;

// Blender's Right view: the camera on +X looking down -X, screen right +Y, up +Z.
Camera right_view(bool orthographic, double distance = 20.0) {
  return test::look_at(Vec3(distance, 0.0, 0.0), Vec3::Zero(), Vec3::UnitZ(), orthographic);
}

Points3 straight_stroke(int n) {
  Points3 p(n, 3);
  for (int j = 0; j < n; ++j) {
    const double f = double(j) / (n - 1);
    p.row(j) << 0.0, -6.0 + 12.0 * f, -2.0 + 4.0 * f;
  }
  return p;
}

// Half a circle of radius 5 in the plane x = 0, left to right over the top.
Points3 arc_stroke(int n) {
  Points3 p(n, 3);
  for (int j = 0; j < n; ++j) {
    const double a = std::numbers::pi * (1.0 - double(j) / (n - 1));
    p.row(j) << 0.0, 5.0 * std::cos(a), 5.0 * std::sin(a) - 1.0;
  }
  return p;
}

// A pen speeding up: sample j at time proportional to sqrt(j).
Eigen::VectorXd accelerating_times(int n) {
  Eigen::VectorXd t(n);
  for (int j = 0; j < n; ++j) t(j) = 0.2 * std::sqrt(double(j));
  return t;
}

// Three connected bones, total length about 2.4, with rolls, somewhere in front of the camera.
ChainRest three_bones() {
  Points3 joints(4, 3);
  joints << 0.3, 1.0, 0.5, 0.5, 1.8, 0.7, 0.2, 2.5, 1.0, 0.4, 3.3, 1.1;
  return test::make_chain(joints, {0.3, -1.1, 2.2});
}

// (kPath: these tests check path following itself.)
BakeInput make_input(Points3 stroke, Eigen::VectorXd dt, const Camera& camera, int frames) {
  return test::curve_input(std::move(stroke), std::move(dt), three_bones(),
                           std::vector<Camera>(static_cast<size_t>(frames), camera), BehaviorChoice::kPath);
}

Points2 project_all(const Camera& c, const Points3& p) {
  Points2 out(p.rows(), 2);
  for (Eigen::Index j = 0; j < p.rows(); ++j) out.row(j) = c.project_vp(p.row(j).transpose()).transpose();
  return out;
}

double extent(const Points2& p) { return (p.colwise().maxCoeff() - p.colwise().minCoeff()).norm(); }

Vec3 joint_ws(const BakeInput& in, const BakeResult& r, Eigen::Index f, int j) {
  return transform_point(in.rig.world_from_armature, r.joints_as.block<1, 3>(f, 3 * j).transpose());
}

// Everything a bake must satisfy, derived from the input alone (no numbers from a run).
void expect_valid_bake(const BakeInput& in, const BakeResult& r) {
  const int n = in.rig.chain.bone_count();
  const auto frames = static_cast<Eigen::Index>(in.rig.cameras.size());
  ASSERT_EQ(r.channels.rows(), frames);
  ASSERT_EQ(r.channels.cols(), 10 * n);
  ASSERT_EQ(r.joints_as.cols(), 3 * (n + 1));
  ASSERT_EQ(r.targets_vp.cols(), 2 * (n + 1));
  ASSERT_EQ(r.targets_vp.rows(), frames);
  EXPECT_TRUE(r.channels.allFinite());
  EXPECT_TRUE(r.joints_as.allFinite());
  EXPECT_TRUE(r.targets_vp.allFinite());
  EXPECT_EQ(r.fallbacks, 0);

  // Timing and parameters are those of the parts.
  const TimingResult timing = clean_timing(test::curve_of(in).stroke_ws,
                                             test::curve_of(in).timing == TimingChoice::kPen ? test::curve_of(in).delta_time : Eigen::VectorXd());
  EXPECT_EQ(r.timing.source, timing.source);
  EXPECT_TRUE(near_vec(r.timing.u, timing.u, 0.0));
  EXPECT_TRUE(near_vec(r.joint_parameters, in.rig.chain.joint_parameters(), 0.0));

  // b: the rest body's projected length over the stroke's, through the first frame's camera.
  const Points3 rest_as = in.rig.chain.joints_as();
  Points3 rest_ws(rest_as.rows(), 3);
  for (Eigen::Index j = 0; j < rest_as.rows(); ++j)
    rest_ws.row(j) = transform_point(in.rig.world_from_armature, rest_as.row(j).transpose()).transpose();
  const Points2 body_vp = project_all(in.rig.cameras[0], rest_ws);
  double body = 0.0;
  for (Eigen::Index j = 1; j < body_vp.rows(); ++j) body += (body_vp.row(j) - body_vp.row(j - 1)).norm();
  // The line follows the C1 curve through the stroke's samples (smooth_polyline, corners at the
  // cusps found on the stroke as drawn in the first view): b is measured on that curve.
  const Points2 stroke_vp0 = project_all(in.rig.cameras[0], test::curve_of(in).stroke_ws);
  std::vector<Eigen::Index> corners;
  for (const Cusp& c : detect_features(Polyline2(stroke_vp0, r.timing.u)).cusps) corners.push_back(c.sample);
  EXPECT_EQ(r.features.cusps.size(), corners.size());
  const auto followed = [&](const Points2& drawn) { return smooth_polyline(Polyline2(drawn, r.timing.u), corners); };
  EXPECT_NEAR(r.body_ratio, body / followed(stroke_vp0).length(), 1e-12);

  for (Eigen::Index f = 0; f < frames; ++f) {
    SCOPED_TRACE(::testing::Message() << "frame " << f);
    const Camera& cam = in.rig.cameras[static_cast<size_t>(f)];
    const Points2 stroke_vp = project_all(cam, test::curve_of(in).stroke_ws);
    const double tol = 1e-9 * extent(stroke_vp);
    const double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
    const Polyline2 line = followed(stroke_vp);
    for (int j = 0; j <= n; ++j) {
      // The target is the followed curve at the sliding window, x(s_j, t) = c((1 - b) t + b s_j),
      // and lies on the stroke as drawn up to the curve's bulge: within 0.3% of the stroke's extent
      // (the recorded strokes' curves stay within 0.11 of a segment's length of it, 1.3e-3 of
      // their length) ...
      const double w = (1.0 - r.body_ratio) * t + r.body_ratio * r.joint_parameters(j);
      const Vec2 target = r.targets_vp.block<1, 2>(f, 2 * j).transpose();
      EXPECT_TRUE(near_vec(target, line.at(w), tol)) << "target " << j;
      double off = std::numeric_limits<double>::infinity();
      for (Eigen::Index k = 0; k + 1 < stroke_vp.rows(); ++k) {
        const Vec2 a = stroke_vp.row(k).transpose(), d = (stroke_vp.row(k + 1) - stroke_vp.row(k)).transpose();
        const double x = d.squaredNorm() > 0.0 ? std::clamp((target - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
        off = std::min(off, (target - a - x * d).norm());
      }
      EXPECT_LE(off, 3e-3 * extent(stroke_vp)) << "target " << j << " off the drawn stroke";
      // ... and the joint lands on it.
      EXPECT_TRUE(near_vec(cam.project_vp(joint_ws(in, r, f, j)), r.targets_vp.block<1, 2>(f, 2 * j).transpose(), tol))
          << "joint " << j;
    }

    // Blender's pose rebuilt from the baked channels puts the heads and the tip on the joints.
    Mat4 parent_pose = in.rig.chain.root_parent_pose_as, parent_rest = in.rig.chain.root_parent_rest_as;
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<size_t>(i);
      const Quat q = r.rotation(f, i);
      EXPECT_NEAR(q.norm(), 1.0, 1e-12);
      const Mat4 pose = test::blender_pose(parent_pose, parent_rest, in.rig.chain.rest_as[k], in.rig.chain.inherit_scale[k],
                                           r.location(f, i), q, r.scale(f, i));
      const double scale_tol = 1e-9 * (1.0 + r.joints_as.row(f).cwiseAbs().maxCoeff());
      EXPECT_TRUE(near_vec(pose.topRightCorner<3, 1>(), r.joints_as.block<1, 3>(f, 3 * i).transpose(), scale_tol))
          << "head of bone " << i;
      EXPECT_TRUE(near_vec(transform_point(pose, Vec3(0.0, in.rig.chain.length[k], 0.0)),
                           r.joints_as.block<1, 3>(f, 3 * (i + 1)).transpose(), scale_tol))
          << "tail of bone " << i;
      parent_pose = pose;
      parent_rest = in.rig.chain.rest_as[k];
    }
    // Continuous quaternions: no sign flips between frames.
    if (f > 0) {
      for (int i = 0; i < n; ++i) {
        const double dot = r.rotation(f, i).coeffs().dot(r.rotation(f - 1, i).coeffs());
        EXPECT_GE(dot, 0.0) << "bone " << i;
      }
    }
  }

  // At the first frame the body's root sits on the stroke's start; at the last its tip on the end.
  const Points2 first_vp = project_all(in.rig.cameras.front(), test::curve_of(in).stroke_ws);
  const Points2 last_vp = project_all(in.rig.cameras.back(), test::curve_of(in).stroke_ws);
  EXPECT_TRUE(near_vec(in.rig.cameras.front().project_vp(joint_ws(in, r, 0, 0)), first_vp.row(0).transpose(),
                       1e-9 * extent(first_vp)));
  if (frames > 1) {
    EXPECT_TRUE(near_vec(in.rig.cameras.back().project_vp(joint_ws(in, r, frames - 1, n)),
                         last_vp.row(last_vp.rows() - 1).transpose(), 1e-9 * extent(last_vp)));
  }
}

TEST(Bake, StraightStrokeOrthographic) {
  const BakeInput in = make_input(straight_stroke(30), Eigen::VectorXd(), right_view(true), 24);
  const BakeResult r = bake(in);
  EXPECT_EQ(r.timing.source, TimingSource::kIndex);
  expect_valid_bake(in, r);
  // On a straight stroke every joint moves forward along it, frame after frame.
  const Vec2 dir = Vec2(12.0, 4.0).normalized();
  for (Eigen::Index f = 1; f < r.targets_vp.rows(); ++f) {
    for (int j = 0; j <= 3; ++j) {
      EXPECT_GE((r.targets_vp.block<1, 2>(f, 2 * j) - r.targets_vp.block<1, 2>(f - 1, 2 * j)).dot(dir.transpose()),
                0.0);
    }
  }
}

TEST(Bake, ArcStrokeWithPenTimingOrthographic) {
  const BakeInput in = make_input(arc_stroke(40), accelerating_times(40), right_view(true), 30);
  const BakeResult r = bake(in);
  EXPECT_EQ(r.timing.source, TimingSource::kPen);
  expect_valid_bake(in, r);
}

TEST(Bake, ArmatureTransformAndPerspective) {
  for (const bool ortho : {true, false}) {
    SCOPED_TRACE(ortho ? "orthographic" : "perspective");
    BakeInput in = make_input(arc_stroke(25), Eigen::VectorXd(), right_view(ortho, 40.0), 12);
    in.rig.world_from_armature = affine(Eigen::AngleAxisd(0.6, Vec3(1.0, 0.3, -0.2).normalized()).toRotationMatrix() * 0.8,
                                    Vec3(-1.0, 0.5, 0.2));
    const BakeResult r = bake(in);
    expect_valid_bake(in, r);
  }
}

TEST(Bake, MovingCameraIsFollowedPerFrame) {
  // The camera orbits a little about the stroke from frame to frame: each frame's targets come from
  // that frame's view of the stroke.
  BakeInput in = make_input(arc_stroke(30), Eigen::VectorXd(), right_view(true), 16);
  for (size_t f = 0; f < in.rig.cameras.size(); ++f) {
    const double a = 0.02 * double(f);
    in.rig.cameras[f] = test::look_at(Vec3(20.0 * std::cos(a), 20.0 * std::sin(a), 1.0), Vec3::Zero(), Vec3::UnitZ(), true);
  }
  const BakeResult r = bake(in);
  expect_valid_bake(in, r);
}

TEST(Bake, CameraTypeChangeIsFollowed) {
  // The same camera matrix, orthographic for the first frames and perspective after: the targets of
  // the later frames must come from the perspective view of the stroke.
  BakeInput in = make_input(arc_stroke(30), Eigen::VectorXd(), right_view(true, 40.0), 10);
  for (size_t f = 5; f < in.rig.cameras.size(); ++f) in.rig.cameras[f].orthographic = false;
  BakeResult r;
  ASSERT_NO_THROW(r = bake(in));
  const Points2 persp = project_all(in.rig.cameras.back(), test::curve_of(in).stroke_ws);
  const Vec2 last_tip = r.targets_vp.block<1, 2>(9, 6).transpose();
  EXPECT_TRUE(last_tip.isApprox(persp.row(persp.rows() - 1).transpose(), 1e-9))
      << "the stroke must be re-projected when the camera changes type";

  expect_valid_bake(in, r);
}

TEST(Bake, SingleFrameIsTheStart) {
  const BakeInput in = make_input(straight_stroke(10), Eigen::VectorXd(), right_view(true), 1);
  const BakeResult r = bake(in);
  expect_valid_bake(in, r);
  EXPECT_TRUE(near_vec(r.targets_vp.block<1, 2>(0, 0).transpose(), Vec2(-6.0, -2.0), 1e-12));
}

TEST(Bake, IndexTimingWhenPenTimingIsOff) {
  BakeInput in = make_input(arc_stroke(20), accelerating_times(20), right_view(true), 8);
  test::curve_of(in).timing = TimingChoice::kIndex;
  const BakeResult r = bake(in);
  EXPECT_EQ(r.timing.source, TimingSource::kIndex);
  EXPECT_TRUE(near_vec(r.timing.u, index_parameter(20), 1e-15));
  expect_valid_bake(in, r);
}

class RecordedBake : public ::testing::TestWithParam<std::string> {};

TEST_P(RecordedBake, RecordedStrokeWithPenTiming) {
  const test::RecordedStroke s = test::load_stroke(GetParam());
  const BakeInput in = make_input(s.position, s.delta_time, right_view(true), 48);
  const BakeResult r = bake(in);
  EXPECT_EQ(r.timing.source, test::recorded_timing_source(GetParam())) << r.timing.note;
  expect_valid_bake(in, r);
}

INSTANTIATE_TEST_SUITE_P(Strokes, RecordedBake, ::testing::ValuesIn(test::recorded_stroke_names()));

TEST(Bake, QuaternionsStayContinuousThroughLoops) {
  // Over the loops the bones turn through full turns: the per-frame solutions change quaternion
  // sign somewhere, and the bake must make them continuous.
  const test::RecordedStroke s = test::load_stroke("loops2_steady");
  const BakeInput in = make_input(s.position, s.delta_time, right_view(true), 120);
  const BakeResult r = bake(in);
  expect_valid_bake(in, r);
  int raw_flips = 0;
  const int n = in.rig.chain.bone_count();
  Points2 targets(n + 1, 2);
  std::vector<Quat> previous;
  for (Eigen::Index f = 0; f < r.targets_vp.rows(); ++f) {
    for (int j = 0; j <= n; ++j) targets.row(j) = r.targets_vp.block<1, 2>(f, 2 * j);
    const ChainPose pose = solve_chain(in.rig.chain, in.rig.world_from_armature, in.rig.cameras[static_cast<size_t>(f)], targets);
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<size_t>(i);
      const Quat baked = r.rotation(f, i);
      EXPECT_TRUE(test::same_rotation(baked, pose.rotation[k], 1e-12)) << "frame " << f << " bone " << i;
      if (f > 0 && pose.rotation[k].dot(previous[k]) < 0.0) ++raw_flips;
    }
    previous = pose.rotation;
  }
  EXPECT_GT(raw_flips, 0) << "the fixture should need sign fixes";
}

TEST(Bake, SolvedInStepsTheResultIsTheOneShotsToTheBit) {
  // A caller showing progress solves the frames a few at a time (solve_next), then solve() the rest:
  // the same bits as one solve(), also where the quaternions need sign fixes across the steps (the
  // loops), each frame has a view of its own (the camera moving) and a twist rolls the bones.
  const test::RecordedStroke s = test::load_stroke("loops2_steady");
  BakeInput in = make_input(s.position, s.delta_time, right_view(true), 120);
  for (size_t f = 60; f < in.rig.cameras.size(); ++f) {
    const double a = 0.01 * double(f - 59);
    in.rig.cameras[f] = test::look_at(Vec3(20.0 * std::cos(a), 20.0 * std::sin(a), 0.5), Vec3::Zero(), Vec3::UnitZ(), true);
  }
  in.layers.push_back(TwistLayer{{{0.0, 0.0, 0.2}, {1.0, 0.5, 1.1}, {0.5, 1.0, -0.7}}});
  const BakeResult once = bake(in);
  for (const Eigen::Index step : {1, 7, 50, 119, 500}) {
    Bake stepped(in);
    EXPECT_EQ(stepped.frame_count(), 120);
    Eigen::Index solved = 0;
    for (int k = 0; k < 3; ++k) {
      solved = stepped.solve_next(step);
      EXPECT_EQ(solved, std::min<Eigen::Index>(120, (k + 1) * step));
      EXPECT_EQ(stepped.frames_solved(), solved);
    }
    const BakeResult r = stepped.solve();
    EXPECT_TRUE(r.channels == once.channels) << "step " << step;
    EXPECT_TRUE(r.joints_as == once.joints_as) << "step " << step;
    EXPECT_TRUE(r.targets_vp == once.targets_vp) << "step " << step;
    EXPECT_EQ(r.fallbacks, once.fallbacks);
    EXPECT_EQ(r.out_of_reach, once.out_of_reach);
    EXPECT_THROW(stepped.solve_next(1), std::logic_error);
  }
}

// ----- Errors ----------------------------------------------------------------------------------

TEST(Bake, TooShortStrokeThrows) {
  EXPECT_THROW(bake(make_input(Points3(0, 3), Eigen::VectorXd(), right_view(true), 5)),
               std::invalid_argument);
  EXPECT_THROW(bake(make_input(straight_stroke(2).topRows(1), Eigen::VectorXd(), right_view(true), 5)),
               std::invalid_argument);
}

TEST(Bake, NoCamerasThrows) {
  EXPECT_THROW(bake(make_input(straight_stroke(10), Eigen::VectorXd(), right_view(true), 0)),
               std::invalid_argument);
}

TEST(Bake, StrokeShorterThanTheBodyThrows) {
  // The body projects to about 2.4 units; a stroke 2 units long cannot carry it.
  Points3 p(5, 3);
  for (int j = 0; j < 5; ++j) p.row(j) << 0.0, 0.5 * j, 0.0;
  EXPECT_THROW(bake(make_input(p, Eigen::VectorXd(), right_view(true), 5)), std::invalid_argument);
  // A longer one can.
  for (int j = 0; j < 5; ++j) p.row(j) << 0.0, 2.0 * j, 0.0;
  EXPECT_NO_THROW(bake(make_input(p, Eigen::VectorXd(), right_view(true), 5)));
}

TEST(Bake, OtherBadInputThrows) {
  BakeInput no_bones = make_input(straight_stroke(10), Eigen::VectorXd(), right_view(true), 3);
  no_bones.rig.chain = ChainRest();
  EXPECT_THROW(bake(no_bones), std::invalid_argument);

  BakeInput flat = make_input(straight_stroke(10), Eigen::VectorXd(), right_view(true), 3);
  flat.rig.world_from_armature(2, 2) = 0.0;
  flat.rig.world_from_armature(0, 0) = 0.0;
  EXPECT_THROW(bake(flat), std::invalid_argument);

  // The stroke behind a perspective camera.
  BakeInput behind = make_input(straight_stroke(10), Eigen::VectorXd(), right_view(false), 3);
  behind.rig.cameras.assign(3, test::look_at(Vec3(-20.0, 0.0, 0.0), Vec3(-40.0, 0.0, 0.0), Vec3::UnitZ(), false));
  EXPECT_THROW(bake(behind), std::invalid_argument);

  BakeInput mismatch =
      make_input(straight_stroke(10), Eigen::VectorXd::LinSpaced(9, 0.0, 1.0), right_view(true), 3);
  EXPECT_THROW(bake(mismatch), std::invalid_argument);
}

}  // namespace
}  // namespace sts
