// Chain matching (chain.hpp): solve_chain on chains of 1, 3 and 8 connected bones with Blender-like
// rest matrices, seen by orthographic and perspective cameras, under identity, rigid, uniformly and
// non-uniformly scaled armature transforms; the rest pose, end-on bones, and local_channels against
// Blender's FULL and NONE inherit-scale rules.
#include "spacetime_sketch/chain.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <tuple>

#include "test_util.hpp"

namespace sts {
namespace {

using test::affine;
using test::near_mat;
using test::near_vec;
using test::same_rotation;
using test::transform_point;

enum class Arm { kIdentity, kRigid, kUniformScale, kNonUniformScale };

std::string arm_name(Arm a) {
  switch (a) {
    case Arm::kIdentity:
      return "Identity";
    case Arm::kRigid:
      return "Rigid";
    case Arm::kUniformScale:
      return "UniformScale";
    case Arm::kNonUniformScale:
      return "NonUniformScale";
  }
  return "?";
}

Mat4 armature_transform(Arm kind, std::mt19937& rng) {
  switch (kind) {
    case Arm::kIdentity:
      return Mat4::Identity();
    case Arm::kRigid:
      return test::random_rigid(rng, 6.0);
    case Arm::kUniformScale:
      return test::random_rigid(rng, 6.0) * affine(Mat3::Identity() * 1.7, Vec3::Zero());
    case Arm::kNonUniformScale:
      // Rotations on both sides, so the scale axes are not the armature's or the camera's.
      return test::random_rigid(rng, 6.0) * affine(Vec3(1.6, 0.7, 1.25).asDiagonal(), Vec3::Zero()) *
             affine(test::random_rotation(rng).toRotationMatrix(), Vec3::Zero());
  }
  return Mat4::Identity();
}

struct Scene {
  ChainRest chain;
  Points3 rest_joints_as;
  Mat4 world_from_armature;
  Camera camera;

  Vec3 to_world(const Vec3& p_as) const { return transform_point(world_from_armature, p_as); }
  Vec2 project(const Vec3& p_as) const { return camera.project_vp(to_world(p_as)); }
  Points2 rest_projection() const {
    Points2 out(rest_joints_as.rows(), 2);
    for (Eigen::Index j = 0; j < rest_joints_as.rows(); ++j)
      out.row(j) = project(rest_joints_as.row(j).transpose()).transpose();
    return out;
  }
  Vec3 view_dir_ws() const { return camera.world_from_camera.topLeftCorner<3, 3>() * Vec3(0.0, 0.0, -1.0); }
  Vec3 eye_as() const {
    return transform_point(world_from_armature.inverse(), camera.world_from_camera.topRightCorner<3, 1>());
  }
};

// A chain of n bones (random rolls) on a gently bending line in the armature's XZ plane, and a
// camera looking at it roughly across that plane from about 12 chain lengths away.
Scene make_scene(int n, bool orthographic, Arm arm, unsigned seed) {
  std::mt19937 rng(seed);
  Scene sc;
  sc.rest_joints_as = test::wavy_joints(n, test::random_vec(rng, -1.0, 1.0), 2.0 + 0.3 * n, rng);
  sc.chain = test::make_chain(sc.rest_joints_as, test::random_rolls(n, rng));
  sc.world_from_armature = armature_transform(arm, rng);
  const Mat3 lin = sc.world_from_armature.topLeftCorner<3, 3>();
  const Vec3 center_ws = sc.to_world(sc.rest_joints_as.colwise().mean().transpose());
  Vec3 normal_ws = (lin.inverse().transpose() * Vec3::UnitY()).normalized();
  normal_ws = (normal_ws + test::random_vec(rng, -0.25, 0.25)).normalized();
  const double size =
      (sc.to_world(sc.rest_joints_as.row(n).transpose()) - sc.to_world(sc.rest_joints_as.row(0).transpose())).norm() +
      1.0;
  sc.camera = test::look_at(center_ws + 12.0 * size * normal_ws, center_ws, lin * Vec3::UnitZ(), orthographic);
  return sc;
}

// The rest projection moved by up to a quarter of the mean projected bone length per joint.
Points2 perturbed_targets(const Scene& sc, unsigned seed, double amount = 0.25) {
  std::mt19937 rng(seed);
  Points2 t = sc.rest_projection();
  double mean = 0.0;
  for (Eigen::Index j = 1; j < t.rows(); ++j) mean += (t.row(j) - t.row(j - 1)).norm();
  mean /= double(t.rows() - 1);
  for (Eigen::Index j = 0; j < t.rows(); ++j) {
    t.row(j) +=
        amount * mean * Vec2(test::random_scalar(rng, -1.0, 1.0), test::random_scalar(rng, -1.0, 1.0)).transpose();
  }
  return t;
}

double extent(const Points2& t) {
  double e = 0.0;
  for (Eigen::Index a = 0; a < t.rows(); ++a)
    for (Eigen::Index b = a + 1; b < t.rows(); ++b) e = std::max(e, (t.row(a) - t.row(b)).norm());
  return e;
}

// The bone's armature-space pose matrix as solve_chain describes it.
Mat4 bone_pose(const ChainPose& pose, int i) {
  return affine(pose.rotation_as[static_cast<size_t>(i)].toRotationMatrix() *
                    Vec3(1.0, pose.stretch[static_cast<size_t>(i)], 1.0).asDiagonal(),
                pose.joints_as.row(i).transpose());
}

// Blender's pose of each bone rebuilt from the local channels, root to tip.
std::vector<Mat4> poses_from_channels(const ChainRest& chain, const ChainPose& pose) {
  std::vector<Mat4> out;
  Mat4 parent_pose = chain.root_parent_pose_as, parent_rest = chain.root_parent_rest_as;
  for (int i = 0; i < chain.bone_count(); ++i) {
    const auto k = static_cast<size_t>(i);
    out.push_back(test::blender_pose(parent_pose, parent_rest, chain.rest_as[k], chain.inherit_scale[k],
                                     pose.location[k], pose.rotation[k], pose.scale[k]));
    parent_pose = out.back();
    parent_rest = chain.rest_as[k];
  }
  return out;
}

// What every solution must satisfy, whatever the camera and armature transform.
void expect_consistent_solution(const Scene& sc, const Points2& targets, const ChainPose& pose) {
  const int n = sc.chain.bone_count();
  ASSERT_EQ(pose.joints_as.rows(), n + 1);
  ASSERT_EQ(static_cast<int>(pose.rotation_as.size()), n);
  ASSERT_EQ(static_cast<int>(pose.location.size()), n);
  EXPECT_TRUE(pose.joints_as.allFinite());
  const double tol = 1e-9 * extent(targets);

  // Every joint projects onto its target.
  for (int j = 0; j <= n; ++j) {
    EXPECT_TRUE(near_vec(sc.project(pose.joints_as.row(j).transpose()), targets.row(j).transpose(), tol))
        << "joint " << j;
  }
  // The root keeps its carried depth: where its parent's pose puts its rest head.
  const Vec3 carried_root_as = transform_point(sc.chain.root_parent_pose_as * sc.chain.root_parent_rest_as.inverse(),
                                               sc.rest_joints_as.row(0).transpose());
  EXPECT_NEAR(sc.camera.depth(sc.to_world(pose.joints_as.row(0).transpose())),
              sc.camera.depth(sc.to_world(carried_root_as)), 1e-9 * (1.0 + sc.camera.depth(sc.to_world(carried_root_as))));

  const std::vector<Mat4> rebuilt = poses_from_channels(sc.chain, pose);
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    SCOPED_TRACE(::testing::Message() << "bone " << i);
    EXPECT_NEAR(pose.rotation_as[k].norm(), 1.0, 1e-12);
    EXPECT_GT(pose.stretch[k], 0.0);
    // The bone is its rest bone turned and stretched along its own axis: its tail is the next joint.
    const Vec3 seg = (pose.joints_as.row(i + 1) - pose.joints_as.row(i)).transpose();
    EXPECT_NEAR(seg.norm(), pose.stretch[k] * sc.chain.length[k], 1e-9 * sc.chain.length[k]);
    EXPECT_TRUE(near_vec(seg, pose.stretch[k] * sc.chain.length[k] * (pose.rotation_as[k] * Vec3::UnitY()),
                         1e-9 * sc.chain.length[k]));
    // Blender's channels give back that pose.
    EXPECT_TRUE(pose.location[k].allFinite() && pose.scale[k].allFinite() && pose.rotation[k].coeffs().allFinite());
    EXPECT_NEAR(pose.rotation[k].norm(), 1.0, 1e-12);
    EXPECT_TRUE(near_mat(rebuilt[k], bone_pose(pose, i), 1e-9 * (1.0 + pose.joints_as.cwiseAbs().maxCoeff())));
    // The channels' scale is the stretch along the bone's Y.
    EXPECT_TRUE(near_vec(pose.scale[k], Vec3(1.0, pose.stretch[k], 1.0), 1e-9));
  }
}

// The segment of bone i as it lies before bone i turns: its rest segment carried by the parent's turn.
Vec3 carried_segment(const Scene& sc, const ChainPose& pose, int i) {
  const Vec3 rest_seg = (sc.rest_joints_as.row(i + 1) - sc.rest_joints_as.row(i)).transpose();
  if (i == 0) return rest_seg;
  const auto p = static_cast<size_t>(i - 1);
  return pose.rotation_as[p].toRotationMatrix() * sc.chain.rest_as[p].topLeftCorner<3, 3>().transpose() * rest_seg;
}

// ----- The parameterised sweep: bones x camera x armature transform --------------------------

using ChainCase = std::tuple<int, bool, Arm>;

std::string case_name(const ::testing::TestParamInfo<ChainCase>& info) {
  const auto& [n, ortho, arm] = info.param;
  return std::to_string(n) + "Bones" + (ortho ? "Ortho" : "Persp") + arm_name(arm);
}

class SolveChain : public ::testing::TestWithParam<ChainCase> {
 protected:
  unsigned seed() const {
    const auto& [n, ortho, arm] = GetParam();
    return 1000u + 17u * static_cast<unsigned>(n) + (ortho ? 5u : 0u) + 101u * static_cast<unsigned>(arm);
  }
};

TEST_P(SolveChain, JointsProjectOntoTargets) {
  const auto& [n, ortho, arm] = GetParam();
  for (unsigned trial = 0; trial < 5; ++trial) {
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    const Scene sc = make_scene(n, ortho, arm, seed() + 7919u * trial);
    const Points2 targets = perturbed_targets(sc, seed() + 31u * trial);
    const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
    EXPECT_EQ(pose.fallbacks, 0);
    expect_consistent_solution(sc, targets, pose);
  }
}

TEST_P(SolveChain, TurnKeepsTheComponentAlongTheViewingRay) {
  // Each bone turns about the viewing ray through its head (orthographic: the view direction), so
  // its component along that ray is its carried segment's, times the stretch.
  const auto& [n, ortho, arm] = GetParam();
  const Scene sc = make_scene(n, ortho, arm, seed() + 3u);
  const Points2 targets = perturbed_targets(sc, seed() + 4u);
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  ASSERT_EQ(pose.fallbacks, 0);
  const Mat3 armature_from_world = sc.world_from_armature.topLeftCorner<3, 3>().inverse();
  for (int i = 0; i < n; ++i) {
    const Vec3 head = pose.joints_as.row(i).transpose();
    const Vec3 axis =
        ortho ? Vec3((armature_from_world * sc.view_dir_ws()).normalized()) : Vec3((head - sc.eye_as()).normalized());
    const Vec3 seg = (pose.joints_as.row(i + 1) - pose.joints_as.row(i)).transpose();
    const Vec3 carried = carried_segment(sc, pose, i);
    EXPECT_NEAR(seg.dot(axis), pose.stretch[static_cast<size_t>(i)] * carried.dot(axis), 1e-9 * carried.norm())
        << "bone " << i;
  }
}

TEST_P(SolveChain, RestProjectionReproducesTheRestPose) {
  const auto& [n, ortho, arm] = GetParam();
  const Scene sc = make_scene(n, ortho, arm, seed() + 5u);
  const Points2 targets = sc.rest_projection();
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  expect_consistent_solution(sc, targets, pose);
  EXPECT_TRUE(near_mat(pose.joints_as, sc.rest_joints_as, 1e-9 * (1.0 + sc.rest_joints_as.cwiseAbs().maxCoeff())));
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(i);
    SCOPED_TRACE(::testing::Message() << "bone " << i);
    EXPECT_NEAR(pose.stretch[k], 1.0, 1e-9);
    EXPECT_TRUE(same_rotation(pose.rotation_as[k], Quat(sc.chain.rest_as[k].topLeftCorner<3, 3>()), 1e-9));
    EXPECT_TRUE(same_rotation(pose.rotation[k], Quat::Identity(), 1e-9));
    EXPECT_TRUE(near_vec(pose.scale[k], Vec3::Ones(), 1e-9));
    EXPECT_TRUE(near_vec(pose.location[k], Vec3::Zero(), 1e-9));
  }
}

INSTANTIATE_TEST_SUITE_P(Chains, SolveChain,
                         ::testing::Combine(::testing::Values(1, 3, 8), ::testing::Bool(),
                                            ::testing::Values(Arm::kIdentity, Arm::kRigid, Arm::kUniformScale,
                                                              Arm::kNonUniformScale)),
                         case_name);

// ----- Orthographic views: the paper's stretch a_i(t) / a_i(0) --------------------------------

using OrthoCase = std::tuple<int, Arm>;

std::string ortho_case_name(const ::testing::TestParamInfo<OrthoCase>& info) {
  return std::to_string(std::get<0>(info.param)) + "Bones" + arm_name(std::get<1>(info.param));
}

// In orthographic views under a similarity armature transform (rotation, translation, uniform
// scale) the turn is one about the world's view direction: the stretch is the paper's
// a_i(t) / a_i(0), and each bone's depth component is only scaled by it. (chain.hpp states that
// under non-uniform object scale only the landing of the joints holds; the SolveChain sweep checks
// that, and TurnKeepsTheComponentAlongTheViewingRay the armature-space form of the depth rule.)
class SolveChainOrthoSimilarity : public ::testing::TestWithParam<OrthoCase> {};

TEST_P(SolveChainOrthoSimilarity, StretchIsTheProjectedLengthRatio) {
  const auto& [n, arm] = GetParam();
  const unsigned seed = 5000u + 13u * static_cast<unsigned>(n) + 101u * static_cast<unsigned>(arm);
  const Scene sc = make_scene(n, true, arm, seed);
  const Points2 rest_vp = sc.rest_projection();
  const Points2 targets = perturbed_targets(sc, seed + 1u, 0.35);
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  ASSERT_EQ(pose.fallbacks, 0);
  for (int i = 0; i < n; ++i) {
    // a_i(t) = |z_{i+1} - z_i|; a_i(0) the rest bone's projected length (the carried segment's as
    // well: the parents' turns about the view direction keep projected lengths).
    const double a_t = (targets.row(i + 1) - targets.row(i)).norm();
    const double a_0 = (rest_vp.row(i + 1) - rest_vp.row(i)).norm();
    const Vec3 head = pose.joints_as.row(i).transpose();
    const double carried_0 = (sc.project(head + carried_segment(sc, pose, i)) - sc.project(head)).norm();
    EXPECT_NEAR(carried_0, a_0, 1e-9 * a_0) << "bone " << i;
    EXPECT_NEAR(pose.stretch[static_cast<size_t>(i)], a_t / a_0, 1e-9 * a_t / a_0) << "bone " << i;
  }
}

TEST_P(SolveChainOrthoSimilarity, DepthComponentIsMultipliedByTheStretch) {
  // A turn about the view direction keeps each bone's depth component: only the stretch scales it.
  const auto& [n, arm] = GetParam();
  const unsigned seed = 6000u + 13u * static_cast<unsigned>(n) + 101u * static_cast<unsigned>(arm);
  const Scene sc = make_scene(n, true, arm, seed);
  const Points2 targets = perturbed_targets(sc, seed + 1u, 0.35);
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  ASSERT_EQ(pose.fallbacks, 0);
  const Vec3 v = sc.view_dir_ws();
  bool some_depth = false;
  for (int i = 0; i < n; ++i) {
    const Vec3 posed =
        sc.to_world(pose.joints_as.row(i + 1).transpose()) - sc.to_world(pose.joints_as.row(i).transpose());
    const Vec3 rest =
        sc.to_world(sc.rest_joints_as.row(i + 1).transpose()) - sc.to_world(sc.rest_joints_as.row(i).transpose());
    EXPECT_NEAR(posed.dot(v), pose.stretch[static_cast<size_t>(i)] * rest.dot(v), 1e-9 * rest.norm()) << "bone " << i;
    some_depth = some_depth || std::abs(rest.dot(v)) > 0.01 * rest.norm();
  }
  EXPECT_TRUE(some_depth) << "the fixture should have bones with a depth component";
}

INSTANTIATE_TEST_SUITE_P(Chains, SolveChainOrthoSimilarity,
                         ::testing::Combine(::testing::Values(1, 3, 8),
                                            ::testing::Values(Arm::kIdentity, Arm::kRigid, Arm::kUniformScale)),
                         ortho_case_name);

TEST(SolveChain, OrthographicStretchAnalytic) {
  // One bone along +X of length 2, camera looking down -Z: targets 3 apart along a diagonal give
  // stretch 1.5 and a turn of 45 degrees about Z.
  Points3 joints(2, 3);
  joints << 0.0, 0.0, 0.0, 2.0, 0.0, 0.0;
  const ChainRest chain = test::make_chain(joints, {0.4});
  Camera cam;
  cam.orthographic = true;
  cam.world_from_camera = test::translation(Vec3(0.0, 0.0, 10.0));
  Points2 targets(2, 2);
  targets << 1.0, 1.0, 1.0 + 3.0 / std::sqrt(2.0), 1.0 + 3.0 / std::sqrt(2.0);
  const ChainPose pose = solve_chain(chain, Mat4::Identity(), cam, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  EXPECT_NEAR(pose.stretch[0], 1.5, 1e-12);
  EXPECT_TRUE(near_vec(pose.joints_as.row(0).transpose(), Vec3(1.0, 1.0, 0.0), 1e-12));
  EXPECT_TRUE(near_vec(pose.joints_as.row(1).transpose(),
                       Vec3(1.0 + 3.0 / std::sqrt(2.0), 1.0 + 3.0 / std::sqrt(2.0), 0.0), 1e-12));
  const Mat3 rest = chain.rest_as[0].topLeftCorner<3, 3>();
  const Quat turn(Eigen::AngleAxisd(std::numbers::pi / 4.0, Vec3::UnitZ()));
  EXPECT_TRUE(same_rotation(pose.rotation_as[0], Quat(turn.toRotationMatrix() * rest), 1e-12));
  // The root's local channels: location is the head's move in the rest frame, rotation the turn in it.
  EXPECT_TRUE(near_vec(pose.location[0], rest.transpose() * Vec3(1.0, 1.0, 0.0), 1e-12));
  EXPECT_TRUE(same_rotation(pose.rotation[0], Quat(rest.transpose() * turn.toRotationMatrix() * rest), 1e-12));
  EXPECT_TRUE(near_vec(pose.scale[0], Vec3(1.0, 1.5, 1.0), 1e-12));
}

// ----- End-on bones and other edge cases -------------------------------------------------------

void expect_all_finite(const ChainPose& pose) {
  EXPECT_TRUE(pose.joints_as.allFinite());
  for (size_t i = 0; i < pose.rotation.size(); ++i) {
    EXPECT_TRUE(pose.rotation_as[i].coeffs().allFinite()) << i;
    EXPECT_TRUE(std::isfinite(pose.stretch[i])) << i;
    EXPECT_TRUE(pose.location[i].allFinite()) << i;
    EXPECT_TRUE(pose.rotation[i].coeffs().allFinite()) << i;
    EXPECT_TRUE(pose.scale[i].allFinite()) << i;
  }
}

TEST(SolveChain, BoneAlongTheViewDirectionFallsBack) {
  // Orthographic camera looking down -Z; the middle bone points exactly along -Z.
  Points3 joints(4, 3);
  joints << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, -1.0, 2.0, 0.5, -1.0;
  const ChainRest chain = test::make_chain(joints, {0.3, -1.2, 2.0});
  Camera cam;
  cam.orthographic = true;
  cam.world_from_camera = test::translation(Vec3(0.0, 0.0, 20.0));
  Points2 targets(4, 2);
  targets << 0.1, 0.2, 1.2, 0.4, 1.5, 0.5, 2.4, 1.3;
  const ChainPose pose = solve_chain(chain, Mat4::Identity(), cam, targets);
  EXPECT_GT(pose.fallbacks, 0);
  expect_all_finite(pose);
  // The end-on bone keeps its carried pose (unstretched), the others still reach their targets.
  EXPECT_DOUBLE_EQ(pose.stretch[1], 1.0);
  for (const int j : {0, 1}) {
    EXPECT_TRUE(near_vec(cam.project_vp(pose.joints_as.row(j).transpose()), targets.row(j).transpose(), 1e-12)) << j;
  }
  EXPECT_TRUE(near_vec(cam.project_vp(pose.joints_as.row(3).transpose()), targets.row(3).transpose(), 1e-12));
}

TEST(SolveChain, BoneAlongTheViewingRayFallsBackInPerspective) {
  // Eye at (1, 0, 10) looking down -Z; the middle bone runs from (1, 0, 0) straight away from it.
  Points3 joints(4, 3);
  joints << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, -1.0, 2.0, 0.5, -1.0;
  const ChainRest chain = test::make_chain(joints, {0.0, 0.7, 0.0});
  Camera cam;
  cam.world_from_camera = test::translation(Vec3(1.0, 0.0, 10.0));
  Points2 targets(4, 2);
  for (int j = 0; j < 2; ++j) targets.row(j) = cam.project_vp(joints.row(j).transpose()).transpose();  // bone 0 stays
  targets.row(2) << 0.01, 0.02;
  targets.row(3) << 0.12, 0.07;
  const ChainPose pose = solve_chain(chain, Mat4::Identity(), cam, targets);
  EXPECT_GT(pose.fallbacks, 0);
  expect_all_finite(pose);
  EXPECT_TRUE(near_vec(cam.project_vp(pose.joints_as.row(3).transpose()), targets.row(3).transpose(), 1e-12));
}

TEST(SolveChain, TargetOnTheHeadFallsBackFinite) {
  // A zero-length target segment: the bone cannot shrink to nothing; it keeps its carried pose.
  Points3 joints(3, 3);
  joints << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0;
  const ChainRest chain = test::make_chain(joints, {0.0, 0.0});
  Camera cam;
  cam.orthographic = true;
  cam.world_from_camera = test::translation(Vec3(0.0, 0.0, 5.0));
  Points2 targets(3, 2);
  targets << 0.0, 0.0, 0.0, 0.0, 1.0, 1.0;
  const ChainPose pose = solve_chain(chain, Mat4::Identity(), cam, targets);
  EXPECT_GT(pose.fallbacks, 0);
  expect_all_finite(pose);
}

TEST(SolveChain, RootWithAParentOutsideTheChain) {
  // The root's parent has moved (rigidly): the chain is carried by it, then matched.
  const Scene base = make_scene(3, true, Arm::kRigid, 77u);
  Scene sc = base;
  std::mt19937 rng(78);
  sc.chain.root_parent_rest_as = test::random_rigid(rng, 2.0);
  sc.chain.root_parent_pose_as =
      sc.chain.root_parent_rest_as *
      affine(Eigen::AngleAxisd(0.4, Vec3(0.2, 1.0, -0.3).normalized()).toRotationMatrix(), Vec3(0.1, -0.2, 0.3));
  const Points2 targets = perturbed_targets(sc, 79u);
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  EXPECT_EQ(pose.fallbacks, 0);
  expect_consistent_solution(sc, targets, pose);
}

class ScaledRootParent : public ::testing::TestWithParam<InheritScale> {};

TEST_P(ScaledRootParent, ChannelsReproduceTheSolvedPose) {
  // The root's parent outside the chain is posed with a non-uniform scale. Whatever the root's
  // inherit mode (FULL passes that scale on as a shear of the root), the baked channels must put
  // Blender's bones on the solved joints.
  Scene sc = make_scene(3, true, Arm::kIdentity, 81u);
  std::mt19937 rng(82);
  sc.chain.inherit_scale[0] = GetParam();
  sc.chain.root_parent_rest_as = test::random_rigid(rng, 2.0);
  sc.chain.root_parent_pose_as = sc.chain.root_parent_rest_as *
                                 affine(Eigen::AngleAxisd(0.3, Vec3(0.5, 1.0, 0.2).normalized()).toRotationMatrix() *
                                            Vec3(1.4, 0.8, 1.1).asDiagonal(),
                                        Vec3(0.1, 0.0, -0.2));
  const Points2 targets = perturbed_targets(sc, 83u);
  const ChainPose pose = solve_chain(sc.chain, sc.world_from_armature, sc.camera, targets);
  // Blender's evaluation of the channels. (With FULL the root is sheared, and the children's NONE
  // mode then orthogonalises it as Blender's orthogonalize_m4_stable does, which the test's simple
  // formula does not: the root is checked against it, the rest through forward_kinematics.)
  std::vector<Mat4> rebuilt;
  Points3 unused_joints;
  forward_kinematics(sc.chain, pose.location, pose.rotation, pose.scale, &rebuilt, &unused_joints);
  EXPECT_TRUE(near_mat(rebuilt[0], poses_from_channels(sc.chain, pose)[0], 1e-9));
  double worst = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Vec3 tail =
        transform_point(rebuilt[static_cast<size_t>(i)], Vec3(0.0, sc.chain.length[static_cast<size_t>(i)], 0.0));
    worst = std::max(worst, (sc.project(tail) - targets.row(i + 1).transpose()).norm());
    worst = std::max(
        worst,
        (sc.project(rebuilt[static_cast<size_t>(i)].topRightCorner<3, 1>()) - targets.row(i).transpose()).norm());
  }
  EXPECT_LE(worst, 1e-9 * extent(targets));
  EXPECT_EQ(pose.fallbacks, 0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(near_mat(rebuilt[static_cast<size_t>(i)], pose.pose_as[static_cast<size_t>(i)], 1e-9)) << "bone " << i;
  }
  // Without the inherited shear, the bones are their rest bones turned and stretched.
  if (GetParam() == InheritScale::kNone) expect_consistent_solution(sc, targets, pose);
}

INSTANTIATE_TEST_SUITE_P(Modes, ScaledRootParent, ::testing::Values(InheritScale::kFull, InheritScale::kNone),
                         [](const ::testing::TestParamInfo<InheritScale>& info) {
                           return info.param == InheritScale::kFull ? std::string("Full") : std::string("None");
                         });

TEST(SolveChain, WrongNumberOfTargetsThrows) {
  const Scene sc = make_scene(3, true, Arm::kIdentity, 90u);
  EXPECT_THROW(solve_chain(sc.chain, sc.world_from_armature, sc.camera, Points2::Zero(3, 2)), std::invalid_argument);
  EXPECT_THROW(solve_chain(sc.chain, sc.world_from_armature, sc.camera, Points2::Zero(5, 2)), std::invalid_argument);
}

// ----- ChainRest ---------------------------------------------------------------------------------

TEST(ChainRest, JointsAndParameters) {
  Points3 joints(4, 3);
  joints << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 1.0;  // lengths 1, 2, 1
  const ChainRest chain = test::make_chain(joints, {0.5, -0.5, 1.0});
  EXPECT_NO_THROW(chain.validate());
  EXPECT_EQ(chain.bone_count(), 3);
  EXPECT_TRUE(near_mat(chain.joints_as(), joints, 1e-15));
  EXPECT_TRUE(near_vec(chain.joint_parameters(), Eigen::Vector4d(0.0, 0.25, 0.75, 1.0), 1e-15));
  // The helper's rest frames are rotations with Y along the bone.
  for (int i = 0; i < 3; ++i) {
    const Mat3 r = chain.rest_as[static_cast<size_t>(i)].topLeftCorner<3, 3>();
    EXPECT_TRUE(near_mat(r.transpose() * r, Mat3::Identity(), 1e-14));
    EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
    EXPECT_TRUE(near_vec(r.col(1), (joints.row(i + 1) - joints.row(i)).normalized().transpose(), 1e-15));
  }
}

TEST(ChainRest, BlenderRestMatrixOfAnUprightBone) {
  // Blender's default bone, head (0, 0, 0), tail (0, 0, 1), roll 0: X = +X, Y = +Z, Z = -Y. A roll
  // turns the X and Z axes about the bone by the right-hand rule.
  const Mat4 m = test::bone_matrix_local(Vec3::Zero(), Vec3(0.0, 0.0, 1.0), 0.0);
  EXPECT_TRUE(near_vec(m.block<3, 1>(0, 0), Vec3(1.0, 0.0, 0.0), 1e-15));
  EXPECT_TRUE(near_vec(m.block<3, 1>(0, 1), Vec3(0.0, 0.0, 1.0), 1e-15));
  EXPECT_TRUE(near_vec(m.block<3, 1>(0, 2), Vec3(0.0, -1.0, 0.0), 1e-15));
  const Mat4 r = test::bone_matrix_local(Vec3(1.0, 2.0, 3.0), Vec3(1.0, 2.0, 5.0), std::numbers::pi / 2.0);
  EXPECT_TRUE(near_vec(r.block<3, 1>(0, 0), Vec3(0.0, 1.0, 0.0), 1e-15));  // +X turned 90 degrees about +Z
  EXPECT_TRUE(near_vec(r.block<3, 1>(0, 1), Vec3(0.0, 0.0, 1.0), 1e-15));
  EXPECT_TRUE(near_vec(r.block<3, 1>(0, 3), Vec3(1.0, 2.0, 3.0), 0.0));
  // A bone pointing down -Y (Blender's special case) is still a rotation with Y along the bone.
  const Mat3 down = test::vec_roll_to_mat3(Vec3(0.0, -1.0, 0.0), 0.3);
  EXPECT_TRUE(near_mat(down.transpose() * down, Mat3::Identity(), 1e-15));
  EXPECT_NEAR(down.determinant(), 1.0, 1e-15);
  EXPECT_TRUE(near_vec(down.col(1), Vec3(0.0, -1.0, 0.0), 1e-15));
}

TEST(ChainRest, InvalidChainsThrow) {
  Points3 joints(3, 3);
  joints << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0;
  const ChainRest good = test::make_chain(joints, {0.0, 0.0});
  EXPECT_THROW(ChainRest().validate(), std::invalid_argument);
  ChainRest c = good;
  c.length.pop_back();
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = good;
  c.inherit_scale.push_back(InheritScale::kNone);
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = good;
  c.length[1] = 0.0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = good;
  c.length[0] = std::nan("");
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = good;
  c.rest_as[1](0, 3) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

// ----- local_channels ----------------------------------------------------------------------------

Vec3 random_scale(std::mt19937& rng) { return test::random_vec(rng, 0.4, 2.5); }

// A parent pose with rotation, translation and non-uniform scale along its own axes (no shear).
Mat4 random_scaled_pose(std::mt19937& rng) {
  return test::random_rigid(rng, 4.0) * affine(random_scale(rng).asDiagonal(), Vec3::Zero());
}

TEST(LocalChannels, RootChannelsDirectly) {
  std::mt19937 rng(101);
  for (int trial = 0; trial < 50; ++trial) {
    const Mat4 rest = test::random_rigid(rng, 3.0);
    const Vec3 loc = test::random_vec(rng, -2.0, 2.0), scale = random_scale(rng);
    const Quat q = test::random_rotation(rng);
    for (const InheritScale mode : {InheritScale::kFull, InheritScale::kNone}) {
      const Mat4 pose = rest * affine(q.toRotationMatrix() * scale.asDiagonal(), loc);
      Vec3 l, s;
      Quat r;
      local_channels(Mat4::Identity(), Mat4::Identity(), rest, mode, pose, &l, &r, &s);
      EXPECT_TRUE(near_vec(l, loc, 1e-11));
      EXPECT_TRUE(same_rotation(r, q, 1e-11));
      EXPECT_TRUE(near_vec(s, scale, 1e-11));
      // Directly: the head's offset and the turn, both in the rest frame.
      const Mat3 rr = rest.topLeftCorner<3, 3>();
      EXPECT_TRUE(near_vec(l, rr.transpose() * (pose.topRightCorner<3, 1>() - rest.topRightCorner<3, 1>()), 1e-11));
    }
  }
}

TEST(LocalChannels, MirroredRootPoseIsReproduced) {
  // A negative scale: the channels may differ (Blender negates all three), but the pose must come back.
  std::mt19937 rng(102);
  const Mat4 rest = test::random_rigid(rng, 3.0);
  const Mat4 pose = rest * affine(test::random_rotation(rng).toRotationMatrix() * Vec3(-1.3, 0.8, 1.1).asDiagonal(),
                                  Vec3(0.5, -0.2, 0.1));
  Vec3 l, s;
  Quat r;
  local_channels(Mat4::Identity(), Mat4::Identity(), rest, InheritScale::kFull, pose, &l, &r, &s);
  EXPECT_TRUE(near_mat(test::blender_pose(Mat4::Identity(), Mat4::Identity(), rest, InheritScale::kFull, l, r, s), pose,
                       1e-11));
}

class LocalChannelsModes : public ::testing::TestWithParam<InheritScale> {};

TEST_P(LocalChannelsModes, ChannelsReproduceTheGivenPose) {
  const InheritScale mode = GetParam();
  std::mt19937 rng(mode == InheritScale::kFull ? 201 : 202);
  for (int trial = 0; trial < 100; ++trial) {
    const Mat4 parent_rest = test::random_rigid(rng, 3.0);
    const Mat4 rest = parent_rest * test::random_rigid(rng, 1.5);
    const Mat4 parent_pose = random_scaled_pose(rng);
    const Vec3 loc = test::random_vec(rng, -1.0, 1.0), scale = random_scale(rng);
    const Quat q = test::random_rotation(rng);
    const Mat4 pose = test::blender_pose(parent_pose, parent_rest, rest, mode, loc, q, scale);
    Vec3 l, s;
    Quat r;
    local_channels(parent_pose, parent_rest, rest, mode, pose, &l, &r, &s);
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    EXPECT_TRUE(near_mat(test::blender_pose(parent_pose, parent_rest, rest, mode, l, r, s), pose, 1e-10));
    EXPECT_TRUE(near_vec(l, loc, 1e-10));
    EXPECT_TRUE(same_rotation(r, q, 1e-10));
    EXPECT_TRUE(near_vec(s, scale, 1e-10));
    EXPECT_NEAR(r.norm(), 1.0, 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(Modes, LocalChannelsModes, ::testing::Values(InheritScale::kFull, InheritScale::kNone),
                         [](const ::testing::TestParamInfo<InheritScale>& info) {
                           return info.param == InheritScale::kFull ? std::string("Full") : std::string("None");
                         });

TEST(LocalChannels, FullAndNoneDifferUnderAScaledParent) {
  // The same pose needs different channels in the two modes when the parent is scaled: the fixture
  // (and the rule) tell the modes apart.
  std::mt19937 rng(301);
  const Mat4 parent_rest = test::random_rigid(rng, 3.0);
  const Mat4 rest = parent_rest * test::random_rigid(rng, 1.5);
  const Mat4 parent_pose = test::random_rigid(rng, 2.0) * affine(Vec3(1.0, 2.0, 1.0).asDiagonal(), Vec3::Zero());
  const Mat4 pose = test::blender_pose(parent_pose, parent_rest, rest, InheritScale::kNone, Vec3(0.1, 0.2, 0.3),
                                       test::random_rotation(rng), Vec3::Ones());
  Vec3 l_full, s_full, l_none, s_none;
  Quat r_full, r_none;
  local_channels(parent_pose, parent_rest, rest, InheritScale::kFull, pose, &l_full, &r_full, &s_full);
  local_channels(parent_pose, parent_rest, rest, InheritScale::kNone, pose, &l_none, &r_none, &s_none);
  EXPECT_TRUE(near_vec(s_none, Vec3::Ones(), 1e-11));
  EXPECT_GT((s_full - Vec3::Ones()).norm(), 0.1);  // FULL must undo the parent's scale
  EXPECT_TRUE(near_vec(l_full, l_none, 1e-11));    // the location uses the full parent pose in both
}

}  // namespace
}  // namespace sts

namespace sts {
namespace {

TEST(JointParameters, ByRestLengthOrEvenly) {
  ChainRest chain;
  for (double y : {0.0, 1.0, 4.0}) {  // bones of lengths 1, 3 and 1 along +Y
    Mat4 m = Mat4::Identity();
    m(1, 3) = y;
    chain.rest_as.push_back(m);
    chain.inherit_scale.push_back(InheritScale::kNone);
  }
  chain.length = {1.0, 3.0, 1.0};
  EXPECT_TRUE(chain.joint_parameters().isApprox((Eigen::VectorXd(4) << 0.0, 0.2, 0.8, 1.0).finished(), 1e-15));
  chain.even_joints = true;
  EXPECT_TRUE(chain.joint_parameters().isApprox(Eigen::VectorXd::LinSpaced(4, 0.0, 1.0), 1e-15));
}

}  // namespace
}  // namespace sts

// ----- The solve's short paths against the general formulas ------------------------------------

namespace sts {
namespace {

// turn_about(axis, c, s) against Eigen's AngleAxis of atan2(s, c), over random axes and angles,
// angles near 0, near a quarter turn and near a half turn from either side (and exactly there, for
// both signs of zero), and (c, s) of any length.
TEST(TurnAbout, MatchesTheAngleAxisOfAtan2) {
  std::mt19937 rng(401);
  const double pi = std::numbers::pi;
  std::vector<double> angles = {0.0, -0.0, 1e-300, -1e-300, 1e-17, -1e-17, 1e-9, -1e-9, 1e-4, -1e-4,
                                pi / 2, -pi / 2, pi / 2 + 1e-13, pi / 2 - 1e-13, -pi / 2 + 1e-13, -pi / 2 - 1e-13,
                                pi, -pi, pi - 1e-15, -pi + 1e-15, pi - 1e-9, -pi + 1e-9, pi - 1e-4, -pi + 1e-4};
  for (int k = 0; k < 2000; ++k) angles.push_back(test::random_scalar(rng, -pi, pi));
  int checked = 0;
  for (const double angle : angles) {
    const Vec3 axis = test::random_rotation(rng) * Vec3::UnitX();
    for (const double r : {1.0, 3e-7, 2.5e5}) {
      const double c = r * std::cos(angle), s = r * std::sin(angle);
      const Quat want(Eigen::AngleAxisd(std::atan2(s, c), axis));
      const Quat got = detail::turn_about(axis, c, s);
      SCOPED_TRACE(::testing::Message() << "angle " << angle << " r " << r);
      ASSERT_TRUE(got.coeffs().allFinite());
      EXPECT_GE(got.w(), 0.0);
      EXPECT_NEAR(got.norm(), 1.0, 1e-15);
      EXPECT_LE((got.coeffs() - want.coeffs()).cwiseAbs().maxCoeff(), 1e-15)
          << "got " << got.coeffs().transpose() << " want " << want.coeffs().transpose();
      ++checked;
    }
  }
  EXPECT_EQ(checked, 3 * static_cast<int>(angles.size()));
  // The exact half turn: c < 0, s = +0 or -0 (atan2 gives +pi or -pi).
  const Vec3 axis = Vec3(1.0, 2.0, 2.0) / 3.0;
  const Eigen::Vector4d half_turn(axis.x(), axis.y(), axis.z(), 0.0);  // coeffs(): x y z w
  EXPECT_LE((detail::turn_about(axis, -2.0, 0.0).coeffs() - half_turn).norm(), 1e-15);
  EXPECT_LE((detail::turn_about(axis, -2.0, -0.0).coeffs() + half_turn).norm(), 1e-15);
}

TEST(TurnAbout, NoLengthOrNotFiniteIsNoTurn) {
  const Vec3 axis = Vec3::UnitZ();
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& [c, s] : std::vector<std::pair<double, double>>{{0.0, 0.0}, {-0.0, 0.0}, {0.0, -0.0}, {nan, 1.0},
                                                                    {1.0, nan}, {inf, 1.0}, {-inf, 0.0}, {1.0, -inf}}) {
    const Quat q = detail::turn_about(axis, c, s);
    EXPECT_TRUE(q.coeffs() == Quat::Identity().coeffs()) << c << " " << s;
  }
}

// The short path for NONE (orthogonal parent columns) against parent_transform's general formula:
// random parents turned and scaled along their axes (scales from 1e-3 to 1e3), random rest offsets.
TEST(NoneFrameFast, MatchesTheGeneralParentTransform) {
  std::mt19937 rng(402);
  for (int trial = 0; trial < 400; ++trial) {
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    const bool extreme = trial % 4 == 3;
    const Vec3 scale = extreme ? Vec3(std::pow(10.0, test::random_scalar(rng, -3.0, 3.0)),
                                      std::pow(10.0, test::random_scalar(rng, -3.0, 3.0)),
                                      std::pow(10.0, test::random_scalar(rng, -3.0, 3.0)))
                               : random_scale(rng);
    const Mat4 parent_pose = test::random_rigid(rng, 4.0) * affine(scale.asDiagonal(), Vec3::Zero());
    const Mat4 parent_rest = test::random_rigid(rng, 3.0);
    const Mat4 rest = parent_rest * test::random_rigid(rng, 1.5);
    const Mat3 offs_lin = (parent_rest.inverse() * rest).topLeftCorner<3, 3>();
    const ParentTransform t = parent_transform(parent_pose, parent_rest, rest, InheritScale::kNone, true, true);
    Mat3 rotscale, to_parent;
    ASSERT_TRUE(detail::none_frame_fast(parent_pose.topLeftCorner<3, 3>(), offs_lin, offs_lin.inverse(), &rotscale,
                                        &to_parent));
    EXPECT_TRUE(near_mat(rotscale, t.rotscale.topLeftCorner<3, 3>(), 1e-15));
    EXPECT_TRUE(near_vec(t.post_scale, Vec3::Ones(), 0.0));
    // The inverse: as the general one, to rounding (rotscale is a rotation).
    EXPECT_TRUE(near_mat(to_parent, t.rotscale.topLeftCorner<3, 3>().inverse(), 1e-14));
    EXPECT_TRUE(near_mat(to_parent * rotscale, Mat3::Identity(), 1e-14));
  }
}

TEST(NoneFrameFast, ShearedParentsTakeTheGeneralPath) {
  // Columns not orthogonal (a non-uniform scale across the parent's axes): Blender straightens
  // them (orthogonalize_stable_y), which the short path does not do.
  std::mt19937 rng(403);
  Mat3 rotscale, to_parent;
  for (const double skew : {0.3, 1e-6, 1e-12}) {
    const Mat4 parent_pose = test::random_rigid(rng, 2.0) * affine(Vec3(1.5, 0.5, 1.0).asDiagonal(), Vec3::Zero()) *
                             affine(Eigen::AngleAxisd(skew, Vec3(1.0, 1.0, 0.0).normalized()).toRotationMatrix(),
                                    Vec3::Zero());
    EXPECT_FALSE(detail::none_frame_fast(parent_pose.topLeftCorner<3, 3>(), Mat3::Identity(), Mat3::Identity(),
                                         &rotscale, &to_parent))
        << skew;
  }
  // A zero-length column cannot be normalised: the general path (which leaves it zero).
  Mat3 flat = Mat3::Identity();
  flat(1, 1) = 0.0;
  EXPECT_FALSE(detail::none_frame_fast(flat, Mat3::Identity(), Mat3::Identity(), &rotscale, &to_parent));
}

}  // namespace
}  // namespace sts

namespace sts {
namespace {

// The solve's channels against local_channels (Blender's general formulas, general inverses) for
// the pose it solved, bone by bone: random lines of up to 8 bones in every inherit mode, with
// inherited rotation and local location on or off, connected or not, the common ancestor anywhere,
// under a root parent that is scaled or sheared, all three stretch modes, both cameras. What the
// solve takes as short paths (NONE's inverse by transpose, each location from the parent's pose
// inverted by its factors) must agree with them to rounding.
TEST(SolveChain, ChannelsAreLocalChannelsOfTheSolvedPose) {
  std::mt19937 rng(404);
  int bones_checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + trial % 8;
    Scene sc = make_scene(n, trial % 2 == 0, static_cast<Arm>(trial % 4), 5000u + static_cast<unsigned>(trial));
    ChainRest& chain = sc.chain;
    chain.common = static_cast<int>(test::random_scalar(rng, 0.0, n - 1e-9));
    chain.bone_stretch = static_cast<BoneStretch>(trial % 3);
    chain.inherit_rotation.clear();
    chain.local_location.clear();
    chain.connected.clear();
    for (int i = 0; i < n; ++i) {
      chain.inherit_scale[static_cast<size_t>(i)] = static_cast<InheritScale>(static_cast<int>(test::random_scalar(rng, 0.0, 5.999)));
      chain.inherit_rotation.push_back(test::random_scalar(rng, 0.0, 1.0) > 0.2);
      chain.local_location.push_back(test::random_scalar(rng, 0.0, 1.0) > 0.2);
      chain.connected.push_back(test::random_scalar(rng, 0.0, 1.0) < 0.3);
    }
    if (trial % 3 != 0) {
      chain.root_parent_rest_as = test::random_rigid(rng, 2.0);
      Mat3 lin = test::random_rotation(rng).toRotationMatrix() * Vec3(1.4, 0.8, 1.1).asDiagonal();
      if (trial % 3 == 2) lin *= test::random_rotation(rng).toRotationMatrix();  // shear
      chain.root_parent_pose_as = chain.root_parent_rest_as * affine(lin, test::random_vec(rng, -0.3, 0.3));
    }
    const Points2 targets = perturbed_targets(sc, 6000u + static_cast<unsigned>(trial), 0.2);
    const ChainPose pose = solve_chain(chain, sc.world_from_armature, sc.camera, targets);
    const double size = 1.0 + pose.joints_as.cwiseAbs().maxCoeff();
    for (int i = 0; i < n; ++i) {
      SCOPED_TRACE(::testing::Message() << "trial " << trial << " bone " << i);
      const auto k = static_cast<size_t>(i);
      const int p = chain.parent_of(i);
      const Mat4& parent_pose = p < 0 ? chain.root_parent_pose_as : pose.pose_as[static_cast<size_t>(p)];
      const Mat4& parent_rest = p < 0 ? chain.root_parent_rest_as : chain.rest_as[static_cast<size_t>(p)];
      Vec3 location, scale;
      Quat rotation;
      local_channels(parent_pose, parent_rest, chain.rest_as[k], chain.inherit_scale[k], pose.pose_as[k], &location,
                     &rotation, &scale, chain.inherit_rotation[k], chain.local_location[k]);
      const double stretch = std::max(1.0, pose.stretch[k]);
      EXPECT_TRUE(near_vec(pose.location[k], location, 1e-10 * size * stretch));
      EXPECT_TRUE(near_vec(pose.scale[k], scale, 1e-10 * stretch));
      EXPECT_TRUE(same_rotation(pose.rotation[k], rotation, 1e-10));
      ++bones_checked;
    }
  }
  EXPECT_GT(bones_checked, 1000);
}

}  // namespace
}  // namespace sts

namespace sts {
namespace {

// ChainSolver::forward_kinematics from a bake's channel row (3x3 parts, short paths) against the
// general one (Blender's parent transforms on 4x4 matrices, ParentTransform::apply), bone by bone
// and joint by joint: random lines of up to 9 bones in every inherit mode, inherited rotation and
// local location on or off, the common ancestor anywhere, under a root parent that is plain,
// scaled or sheared; rest matrices exact or rounded to float (Blender's matrix_local: columns then
// orthogonal only to about 1e-7); random quaternions of any length (now and then zero), scales
// (now and then negative or uneven), locations.
TEST(ForwardKinematics, FromChannelsMatchesTheGeneralOne) {
  std::mt19937 rng(405);
  int bones_checked = 0, none_under_straight_parents = 0;
  std::vector<ChainSolver::BonePose> fast_poses;  // reused from trial to trial, as a bake does
  Points3 fast_joints;
  for (int trial = 0; trial < 600; ++trial) {
    const int n = 1 + trial % 9;
    Scene sc = make_scene(n, true, Arm::kIdentity, 7000u + static_cast<unsigned>(trial));
    ChainRest& chain = sc.chain;
    chain.common = static_cast<int>(test::random_scalar(rng, 0.0, n - 1e-9));
    const bool all_none = trial % 5 == 0;  // a bake's line: FULL root, NONE children
    chain.inherit_rotation.clear();
    chain.local_location.clear();
    for (int i = 0; i < n; ++i) {
      if (!all_none) {
        chain.inherit_scale[static_cast<size_t>(i)] =
            static_cast<InheritScale>(static_cast<int>(test::random_scalar(rng, 0.0, 5.999)));
      }
      chain.inherit_rotation.push_back(all_none || test::random_scalar(rng, 0.0, 1.0) > 0.2);
      chain.local_location.push_back(all_none || test::random_scalar(rng, 0.0, 1.0) > 0.2);
    }
    if (trial % 7 == 3) {
      for (Mat4& m : chain.rest_as) m = m.cast<float>().cast<double>();
    }
    if (trial % 3 != 0) {
      chain.root_parent_rest_as = test::random_rigid(rng, 2.0);
      Mat3 lin = test::random_rotation(rng).toRotationMatrix() * Vec3(1.4, 0.8, 1.1).asDiagonal();
      if (trial % 3 == 2) lin *= test::random_rotation(rng).toRotationMatrix();  // shear
      chain.root_parent_pose_as = chain.root_parent_rest_as * affine(lin, test::random_vec(rng, -0.3, 0.3));
    }
    std::vector<Vec3> location, scale;
    std::vector<Quat> rotation;
    Eigen::VectorXd row(10 * n);
    for (int i = 0; i < n; ++i) {
      Quat q = test::random_rotation(rng);
      q.coeffs() *= test::random_scalar(rng, 0.2, 3.0);  // not normalised: Blender normalises
      if (test::random_scalar(rng, 0.0, 1.0) < 0.03) q.coeffs().setZero();
      Vec3 s = test::random_scalar(rng, 0.0, 1.0) < 0.5 ? Vec3(Vec3::Ones() * test::random_scalar(rng, 0.5, 2.0))
                                                         : random_scale(rng);
      if (test::random_scalar(rng, 0.0, 1.0) < 0.1) s.x() = -s.x();
      const Vec3 l = test::random_vec(rng, -0.5, 0.5);
      rotation.push_back(q);
      scale.push_back(s);
      location.push_back(l);
      row.segment<4>(10 * i) << q.w(), q.x(), q.y(), q.z();
      row.segment<3>(10 * i + 4) = s;
      row.segment<3>(10 * i + 7) = l;
    }
    const ChainSolver solver(chain);
    std::vector<Mat4> pose_as;
    Points3 joints;
    solver.forward_kinematics(location, rotation, scale, &pose_as, &joints);
    solver.forward_kinematics(row.data(), &fast_poses, &fast_joints);
    ASSERT_EQ(fast_poses.size(), static_cast<size_t>(n));
    ASSERT_EQ(fast_joints.rows(), joints.rows());
    double size = 1.0;
    for (const Mat4& m : pose_as) size = std::max(size, m.cwiseAbs().maxCoeff());
    for (int i = 0; i < n; ++i) {
      SCOPED_TRACE(::testing::Message() << "trial " << trial << " bone " << i);
      const auto k = static_cast<size_t>(i);
      const Mat3 lin = pose_as[k].topLeftCorner<3, 3>();
      EXPECT_TRUE(near_mat(fast_poses[k].lin, lin, 1e-12 * std::max(1.0, lin.cwiseAbs().maxCoeff())));
      EXPECT_TRUE(near_vec(fast_poses[k].t, pose_as[k].topRightCorner<3, 1>(), 1e-12 * size));
      const int p = chain.parent_of(i);
      if (p >= 0 && chain.inherit_scale[k] == InheritScale::kNone && chain.inherit_rotation[k]) {
        const Mat3 pp = pose_as[static_cast<size_t>(p)].topLeftCorner<3, 3>();
        const Mat3 gram = pp.transpose() * pp;
        if (std::abs(gram(0, 1)) + std::abs(gram(0, 2)) + std::abs(gram(1, 2)) <= 1e-15 * gram.trace()) {
          ++none_under_straight_parents;
        }
      }
      ++bones_checked;
    }
    EXPECT_TRUE(near_mat(fast_joints, joints, 1e-12 * size)) << "trial " << trial;
  }
  EXPECT_GT(bones_checked, 2500);
  EXPECT_GT(none_under_straight_parents, 300);  // the short path taken often
}

}  // namespace
}  // namespace sts
