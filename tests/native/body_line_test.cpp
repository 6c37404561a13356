// Body lines beyond a plain chain (chain.hpp): lines through a common ancestor (a shark-like tail
// pointing the other way, hip-like sides attached off the ancestor's axis), single bones, a root
// connected to its parent, the rigid and volume bone modes, and every Blender inherit mode kept as
// the user set it. What each must satisfy: every joint projects onto its target, and Blender's
// evaluation of the solved channels (forward_kinematics, checked against Blender itself by the
// Blender tests) gives back the solved joints.
#include "spacetime_sketch/chain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "test_util.hpp"

namespace sts {
namespace {

using test::affine;
using test::near_mat;
using test::near_vec;
using test::transform_point;

struct Line {
  ChainRest chain;
  Mat4 world_from_armature = Mat4::Identity();
  Camera camera;

  Vec2 project(const Vec3& p_as) const { return camera.project_vp(transform_point(world_from_armature, p_as)); }
  Points2 project_all(const Points3& joints_as) const {
    Points2 out(joints_as.rows(), 2);
    for (Eigen::Index j = 0; j < joints_as.rows(); ++j) out.row(j) = project(joints_as.row(j).transpose()).transpose();
    return out;
  }
  double size() const {
    double s = 0.0;
    for (const double l : chain.length) s += l;
    return s;
  }
};

void add_bone(ChainRest* chain, const Vec3& head, const Vec3& tail, double roll, bool connected = false) {
  chain->rest_as.push_back(test::bone_matrix_local(head, tail, roll));
  chain->length.push_back((tail - head).norm());
  chain->inherit_scale.push_back(chain->rest_as.size() == 1 ? InheritScale::kFull : InheritScale::kNone);
  chain->connected.push_back(connected);
}

// A shark-like body: the common ancestor points forward (-Y); the tail side hangs from its head
// and points back (+Y), the head side is connected at its tail. Line order: tail tip .. head tip.
Line shark(bool orthographic) {
  Line s;
  ChainRest& c = s.chain;
  // Tail side, line order from the tip inwards: tail.2, tail.1, tail.0 (tail.0's parent is the ancestor).
  add_bone(&c, Vec3(0.0, 1.4, 0.45), Vec3(0.0, 1.8, 0.5), 0.1);
  add_bone(&c, Vec3(0.0, 0.8, 0.42), Vec3(0.0, 1.4, 0.45), -0.2, true);
  add_bone(&c, Vec3(0.0, 0.3, 0.4), Vec3(0.0, 0.8, 0.42), 0.0);  // unconnected, head on the ancestor's head
  add_bone(&c, Vec3(0.0, 0.3, 0.4), Vec3(0.0, 0.0, 0.39), 0.0);  // the common ancestor
  add_bone(&c, Vec3(0.0, 0.0, 0.39), Vec3(0.0, -0.3, 0.4), 0.3, true);
  add_bone(&c, Vec3(0.0, -0.3, 0.4), Vec3(0.0, -0.6, 0.41), -0.1, true);
  c.common = 3;
  c.inherit_scale = std::vector<InheritScale>(6, InheritScale::kNone);
  s.world_from_armature = affine(Eigen::AngleAxisd(0.3, Vec3::UnitZ()).toRotationMatrix() * 2.0, Vec3(0.5, -1.0, 0.2));
  s.camera = test::look_at(Vec3(9.0, 1.0, 2.0), Vec3(0.5, -0.5, 1.0), Vec3::UnitZ(), orthographic);
  return s;
}

// A hip-like body: both sides hang from points off the ancestor's axis (left and right hips), so
// the ancestor's part of the line runs across it. Line order: left foot .. right foot.
Line hips(bool orthographic) {
  Line s;
  ChainRest& c = s.chain;
  add_bone(&c, Vec3(0.3, 0.05, 0.5), Vec3(0.3, 0.0, 0.0), 0.0, true);   // left shin
  add_bone(&c, Vec3(0.3, 0.0, 1.0), Vec3(0.3, 0.05, 0.5), 0.0, true);   // left thigh (child of the hips)
  add_bone(&c, Vec3(0.0, 0.0, 1.0), Vec3(0.0, 0.0, 1.3), 0.0);          // hips: the common ancestor
  add_bone(&c, Vec3(-0.3, 0.0, 1.0), Vec3(-0.3, 0.05, 0.5), 0.0);       // right thigh
  add_bone(&c, Vec3(-0.3, 0.05, 0.5), Vec3(-0.3, 0.0, 0.0), 0.0, true);  // right shin
  c.common = 2;
  c.connected[1] = false;
  c.inherit_scale = std::vector<InheritScale>(5, InheritScale::kNone);
  s.camera = test::look_at(Vec3(1.0, -9.0, 1.2), Vec3(0.0, 0.0, 0.7), Vec3::UnitZ(), orthographic);
  return s;
}

Points2 perturbed(const Line& s, unsigned seed, double amount) {
  std::mt19937 rng(seed);
  Points2 t = s.project_all(s.chain.joints_as());
  double mean = 0.0;
  for (Eigen::Index j = 1; j < t.rows(); ++j) mean += (t.row(j) - t.row(j - 1)).norm();
  mean /= double(t.rows() - 1);
  for (Eigen::Index j = 0; j < t.rows(); ++j) {
    t.row(j) += amount * mean * Vec2(test::random_scalar(rng, -1, 1), test::random_scalar(rng, -1, 1)).transpose();
  }
  return t;
}

double extent(const Points2& t) { return (t.colwise().maxCoeff() - t.colwise().minCoeff()).norm(); }

// Joints on their targets, and forward kinematics of the channels giving back poses and joints.
void expect_solution(const Line& s, const Points2& targets, const ChainPose& pose, double landing_tol = 1e-9) {
  ASSERT_EQ(pose.joints_as.rows(), targets.rows());
  EXPECT_TRUE(pose.joints_as.allFinite());
  const Points2 landed = s.project_all(pose.joints_as);
  for (Eigen::Index j = 0; j < targets.rows(); ++j) {
    EXPECT_TRUE(near_vec(landed.row(j).transpose(), targets.row(j).transpose(), landing_tol * extent(targets)))
        << "joint " << j;
  }
  std::vector<Mat4> fk_pose;
  Points3 fk_joints;
  forward_kinematics(s.chain, pose.location, pose.rotation, pose.scale, &fk_pose, &fk_joints);
  EXPECT_TRUE(near_mat(fk_joints, pose.joints_as, 1e-9 * s.size()));
  for (size_t i = 0; i < fk_pose.size(); ++i) {
    EXPECT_TRUE(near_mat(fk_pose[i], pose.pose_as[i], 1e-9 * (1.0 + s.size()))) << "bone " << i;
  }
}

TEST(BodyLine, SharkJointsRunFromTailTipToHeadTip) {
  const Line s = shark(true);
  const auto refs = s.chain.joint_refs();
  // tail.2 tail, heads of tail.2, tail.1, tail.0 (= the ancestor's head), heads of the two head
  // bones (the first = the ancestor's tail), the head tip's tail.
  ASSERT_EQ(refs.size(), 7u);
  EXPECT_TRUE(refs[0].tail && refs[0].bone == 0);
  EXPECT_EQ(refs[3].bone, 2);
  EXPECT_FALSE(refs[3].tail);
  EXPECT_EQ(refs[4].bone, 4);
  EXPECT_TRUE(refs[6].tail && refs[6].bone == 5);
  const Points3 j = s.chain.joints_as();
  EXPECT_TRUE(near_vec(j.row(3).transpose(), Vec3(0.0, 0.3, 0.4), 1e-15));
  EXPECT_TRUE(near_vec(j.row(4).transpose(), Vec3(0.0, 0.0, 0.39), 1e-15));
  const Eigen::VectorXd u = s.chain.joint_parameters();
  EXPECT_DOUBLE_EQ(u(0), 0.0);
  EXPECT_DOUBLE_EQ(u(6), 1.0);
  for (Eigen::Index k = 1; k < u.size(); ++k) EXPECT_GT(u(k), u(k - 1));
}

class LineCases : public ::testing::TestWithParam<bool> {};

TEST_P(LineCases, SharkRestProjectionGivesTheRestPose) {
  const Line s = shark(GetParam());
  const Points2 targets = s.project_all(s.chain.joints_as());
  const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  expect_solution(s, targets, pose);
  EXPECT_TRUE(near_mat(pose.joints_as, s.chain.joints_as(), 1e-9));
  for (size_t i = 0; i < pose.rotation.size(); ++i) {
    EXPECT_NEAR(std::abs(pose.rotation[i].w()), 1.0, 1e-9) << i;
    EXPECT_TRUE(near_vec(pose.scale[i], Vec3::Ones(), 1e-9)) << i;
    EXPECT_TRUE(near_vec(pose.location[i], Vec3::Zero(), 1e-9)) << i;
  }
}

TEST_P(LineCases, SharkLandsOnPerturbedTargets) {
  const Line s = shark(GetParam());
  for (unsigned trial = 0; trial < 5; ++trial) {
    const Points2 targets = perturbed(s, 10u + trial, 0.3);
    const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
    EXPECT_EQ(pose.fallbacks, 0);
    expect_solution(s, targets, pose);
    // The ancestor's head is where the tail side starts (it turned about it and keeps it).
    EXPECT_TRUE(near_vec(pose.pose_as[3].topRightCorner<3, 1>(), pose.joints_as.row(3).transpose(), 1e-12));
  }
}

TEST_P(LineCases, HipsLandOnPerturbedTargetsWithTheAncestorUnstretched) {
  const Line s = hips(GetParam());
  // The body turned a little about the vertical through the hips (so their part of the line is
  // within reach on screen), the feet moved.
  Points3 turned = s.chain.joints_as();
  const Mat3 spin = Eigen::AngleAxisd(0.4, Vec3::UnitZ()).toRotationMatrix();
  for (Eigen::Index j = 0; j < turned.rows(); ++j) turned.row(j) = (spin * turned.row(j).transpose()).transpose();
  for (unsigned trial = 0; trial < 5; ++trial) {
    Points2 targets = perturbed(s, 40u + trial, 0.1);
    const Points2 spun = s.project_all(turned);
    targets.row(2) = spun.row(2);
    targets.row(3) = spun.row(3);
    const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
    EXPECT_EQ(pose.fallbacks, 0);
    EXPECT_EQ(pose.out_of_reach, 0);
    expect_solution(s, targets, pose);
    // The hips do not stretch along their own (vertical) axis for a line across them: the thighs
    // move apart or together through their location instead.
    EXPECT_TRUE(near_vec(pose.scale[2], Vec3::Ones(), 1e-12));
  }
}

TEST_P(LineCases, SingleBoneIsOneSegment) {
  Line s;
  add_bone(&s.chain, Vec3(0.2, 0.0, 0.1), Vec3(0.9, 0.1, 0.6), 0.7);
  s.camera = test::look_at(Vec3(0.3, -8.0, 0.5), Vec3(0.5, 0.0, 0.3), Vec3::UnitZ(), GetParam());
  ASSERT_EQ(s.chain.joint_refs().size(), 2u);
  const Points2 targets = perturbed(s, 7u, 0.4);
  const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  expect_solution(s, targets, pose);
}

TEST_P(LineCases, ConnectedRootTurnsAndStretchesAboutItsFixedHead) {
  Line s;
  add_bone(&s.chain, Vec3(0.0, 0.0, 1.0), Vec3(0.0, 0.0, 1.5), 0.0, true);
  add_bone(&s.chain, Vec3(0.0, 0.0, 1.5), Vec3(0.1, 0.0, 2.0), 0.2, true);
  // Its parent (outside the line) ends where the root starts, and is posed.
  s.chain.root_parent_rest_as = test::bone_matrix_local(Vec3::Zero(), Vec3(0.0, 0.0, 1.0), 0.0);
  s.chain.root_parent_pose_as = s.chain.root_parent_rest_as * affine(Eigen::AngleAxisd(0.2, Vec3::UnitX()).toRotationMatrix(), Vec3::Zero());
  s.camera = test::look_at(Vec3(6.0, -6.0, 1.5), Vec3(0.0, 0.0, 1.5), Vec3::UnitZ(), GetParam());
  const Vec3 fixed_head = transform_point(s.chain.root_parent_pose_as, Vec3(0.0, 1.0, 0.0));
  Points2 targets = perturbed(s, 3u, 0.3);
  targets.row(0) = s.project(fixed_head).transpose();
  const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  expect_solution(s, targets, pose);
  EXPECT_TRUE(near_vec(pose.joints_as.row(0).transpose(), fixed_head, 1e-12));
  EXPECT_TRUE(near_vec(pose.location[0], Vec3::Zero(), 1e-12));
}

TEST_P(LineCases, RigidModeKeepsLengthsAndSolvesDepth) {
  Line s = shark(GetParam());
  s.chain.bone_stretch = BoneStretch::kRigid;
  for (unsigned trial = 0; trial < 5; ++trial) {
    const Points2 targets = perturbed(s, 70u + trial, 0.15);
    const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
    std::vector<Mat4> fk;
    Points3 fk_joints;
    forward_kinematics(s.chain, pose.location, pose.rotation, pose.scale, &fk, &fk_joints);
    for (size_t i = 0; i < fk.size(); ++i) {
      const double len = (transform_point(fk[i], Vec3(0.0, s.chain.length[i], 0.0)) - fk[i].topRightCorner<3, 1>()).norm();
      EXPECT_NEAR(len, s.chain.length[i], 1e-9 * s.chain.length[i]) << "bone " << i;
      EXPECT_TRUE(near_vec(pose.scale[i], Vec3::Ones(), 0.0)) << "bone " << i;
    }
    if (pose.out_of_reach == 0) expect_solution(s, targets, pose);
  }
}

TEST_P(LineCases, RigidModeOutOfReachPointsAtTheRay) {
  Line s;
  add_bone(&s.chain, Vec3(0.0, 0.0, 0.0), Vec3(1.0, 0.0, 0.0), 0.0);
  s.chain.bone_stretch = BoneStretch::kRigid;
  s.camera = test::look_at(Vec3(0.5, -10.0, 0.0), Vec3(0.5, 0.0, 0.0), Vec3::UnitZ(), GetParam());
  Points2 targets = s.project_all(s.chain.joints_as());
  targets.row(1) = 3.0 * targets.row(1) - 2.0 * targets.row(0);  // three bone lengths away on screen
  const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
  EXPECT_EQ(pose.out_of_reach, 1);
  EXPECT_EQ(pose.fallbacks, 0);
  EXPECT_NEAR((pose.joints_as.row(1) - pose.joints_as.row(0)).norm(), 1.0, 1e-12);
  // Loose: the bone points along the target ray's nearest point, so its end projects on the
  // screen segment towards the target.
  const Vec2 head = s.project(pose.joints_as.row(0).transpose()), tail = s.project(pose.joints_as.row(1).transpose());
  const Vec2 want = (targets.row(1) - targets.row(0)).transpose().normalized();
  EXPECT_NEAR((tail - head).normalized().dot(want), 1.0, 1e-9);
}

TEST_P(LineCases, VolumeModeScalesTheOtherAxesByOneOverRootStretch) {
  Line s = shark(GetParam());
  s.chain.bone_stretch = BoneStretch::kVolume;
  const Points2 targets = perturbed(s, 90u, 0.3);
  const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
  expect_solution(s, targets, pose);
  bool stretched = false;
  for (size_t i = 0; i < pose.scale.size(); ++i) {
    const double y = pose.scale[i].y();
    EXPECT_NEAR(pose.scale[i].x(), 1.0 / std::sqrt(y), 1e-12) << i;
    EXPECT_NEAR(pose.scale[i].z(), 1.0 / std::sqrt(y), 1e-12) << i;
    EXPECT_NEAR(pose.scale[i].prod(), 1.0, 1e-12) << i;
    stretched = stretched || std::abs(y - 1.0) > 0.01;
  }
  EXPECT_TRUE(stretched);
}

INSTANTIATE_TEST_SUITE_P(Views, LineCases, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& info) { return info.param ? "Ortho" : "Persp"; });

// ----- Inherit modes kept as the user set them (the stretch passes down) ------------------------

struct ModeCase {
  InheritScale inherit;
  bool inherit_rotation;
  bool local_location;
};

class KeptInheritance : public ::testing::TestWithParam<ModeCase> {};

TEST_P(KeptInheritance, JointsLandAndChannelsGiveThemBack) {
  const ModeCase m = GetParam();
  std::mt19937 rng(123);
  Line s;
  s.chain = test::make_chain(test::wavy_joints(5, Vec3(0.1, 0.2, 0.0), 3.0, rng), test::random_rolls(5, rng));
  for (size_t i = 1; i < 5; ++i) s.chain.inherit_scale[i] = m.inherit;
  s.chain.inherit_rotation = {true, true, m.inherit_rotation, true, m.inherit_rotation};
  s.chain.local_location = {true, m.local_location, true, m.local_location, true};
  s.world_from_armature = test::random_rigid(rng, 3.0) * affine(Vec3(1.3, 0.8, 1.1).asDiagonal(), Vec3::Zero());
  const Vec3 centre = transform_point(s.world_from_armature, s.chain.joints_as().colwise().mean().transpose());
  s.camera = test::look_at(centre + Vec3(2.0, -30.0, 5.0), centre, Vec3::UnitZ(), false);
  for (unsigned trial = 0; trial < 4; ++trial) {
    const Points2 targets = perturbed(s, 200u + trial, 0.3);
    const ChainPose pose = solve_chain(s.chain, s.world_from_armature, s.camera, targets);
    EXPECT_EQ(pose.fallbacks, 0);
    expect_solution(s, targets, pose, 1e-8);
  }
}

TEST_P(KeptInheritance, LocalChannelsInvertTheParentTransform) {
  const ModeCase m = GetParam();
  std::mt19937 rng(321);
  for (int trial = 0; trial < 10; ++trial) {
    const Mat4 parent_rest = test::random_rigid(rng, 2.0);
    // A sheared, unevenly scaled parent pose: what an inherited stretch makes.
    const Mat4 parent_pose = test::random_rigid(rng, 2.0) *
                             affine(test::random_rotation(rng).toRotationMatrix() * Vec3(1.5, 0.7, 1.2).asDiagonal() *
                                        test::random_rotation(rng).toRotationMatrix(),
                                    Vec3::Zero());
    const Mat4 rest = test::random_rigid(rng, 2.0);
    const Vec3 loc = test::random_vec(rng, -1.0, 1.0);
    const Quat rot = test::random_rotation(rng);
    const Vec3 scale(0.8, 1.7, 0.9);
    const ParentTransform t = parent_transform(parent_pose, parent_rest, rest, m.inherit, m.inherit_rotation, m.local_location);
    const Mat4 pose = t.apply(loc, rot, scale);
    Vec3 l, s;
    Quat q;
    local_channels(parent_pose, parent_rest, rest, m.inherit, pose, &l, &q, &s, m.inherit_rotation, m.local_location);
    EXPECT_TRUE(near_vec(l, loc, 1e-9));
    EXPECT_TRUE(near_vec(s, scale, 1e-9));
    EXPECT_TRUE(test::same_rotation(q, rot, 1e-9));
  }
}

TEST(KeptInheritance, FullAndNoneMatchTheIndependentFormulas) {
  std::mt19937 rng(77);
  const Mat4 parent_rest = test::random_rigid(rng, 2.0);
  const Mat4 parent_pose =
      test::random_rigid(rng, 2.0) * affine(test::random_rotation(rng).toRotationMatrix() * Vec3(1.5, 0.7, 1.2).asDiagonal(),
                                            Vec3::Zero());
  const Mat4 rest = test::random_rigid(rng, 2.0);
  const Vec3 loc(0.1, -0.3, 0.2), scale(1.0, 1.4, 1.0);
  const Quat rot = test::random_rotation(rng);
  for (const InheritScale mode : {InheritScale::kFull, InheritScale::kNone}) {
    EXPECT_TRUE(near_mat(parent_transform(parent_pose, parent_rest, rest, mode, true, true).apply(loc, rot, scale),
                         test::blender_pose(parent_pose, parent_rest, rest, mode, loc, rot, scale), 1e-12));
  }
}

std::string mode_name(const ::testing::TestParamInfo<ModeCase>& info) {
  static const char* names[] = {"Full", "FixShear", "Average", "Aligned", "None", "NoneLegacy"};
  return std::string(names[static_cast<int>(info.param.inherit)]) + (info.param.inherit_rotation ? "" : "Hinge") +
         (info.param.local_location ? "" : "WorldLoc");
}

INSTANTIATE_TEST_SUITE_P(
    Modes, KeptInheritance,
    ::testing::Values(ModeCase{InheritScale::kFull, true, true}, ModeCase{InheritScale::kFixShear, true, true},
                      ModeCase{InheritScale::kAverage, true, true}, ModeCase{InheritScale::kAligned, true, true},
                      ModeCase{InheritScale::kNone, true, true}, ModeCase{InheritScale::kNoneLegacy, true, true},
                      ModeCase{InheritScale::kFull, false, true}, ModeCase{InheritScale::kFixShear, false, true},
                      ModeCase{InheritScale::kAligned, false, true}, ModeCase{InheritScale::kNone, false, false},
                      ModeCase{InheritScale::kFull, true, false}),
    mode_name);

}  // namespace
}  // namespace sts
