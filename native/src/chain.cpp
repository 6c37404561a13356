#include "spacetime_sketch/chain.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sts {

namespace {

Mat3 normalized_columns(const Mat3& m) {
  Mat3 r;
  for (int k = 0; k < 3; ++k) {
    const double len = m.col(k).norm();
    r.col(k) = len > 0.0 ? Vec3(m.col(k) / len) : Vec3::Zero();
  }
  return r;
}

Mat4 affine(const Mat3& linear, const Vec3& translation) {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = linear;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Vec3 transform_point(const Mat4& m, const Vec3& p) { return (m * p.homogeneous()).head<3>(); }

}  // namespace

void ChainRest::validate() const {
  const auto n = rest_as.size();
  if (n == 0) throw std::invalid_argument("the chain has no bones");
  if (length.size() != n || inherit_scale.size() != n) {
    throw std::invalid_argument("chain arrays differ in size");
  }
  if (inherit_scale[0] == InheritScale::kFull) {
    // The root's parent passes its scale to the root in FULL mode; scaled unevenly (or sheared),
    // that is a shear of the root that a turn and a stretch cannot undo.
    const Mat3 m = root_parent_pose_as.topLeftCorner<3, 3>() * root_parent_rest_as.topLeftCorner<3, 3>().inverse();
    const Mat3 gram = m.transpose() * m;
    const double mean = gram.trace() / 3.0;
    if (!((gram - mean * Mat3::Identity()).norm() <= 1e-9 * mean)) {
      throw std::invalid_argument(
          "the root bone's parent is posed with an uneven scale, which the root inherits (Inherit Scale: Full) "
          "and the match cannot undo: set the root bone's Inherit Scale to None, or scale its parent evenly");
    }
  }
  for (size_t i = 0; i < n; ++i) {
    if (!rest_as[i].allFinite() || !std::isfinite(length[i])) {
      throw std::invalid_argument("a bone of the chain has a non-finite rest matrix or length");
    }
    if (!(length[i] > 0.0)) {
      std::ostringstream msg;
      msg << "bone " << i << " of the chain has zero length";
      throw std::invalid_argument(msg.str());
    }
  }
}

Points3 ChainRest::joints_as() const {
  const int n = bone_count();
  Points3 joints(n + 1, 3);
  for (int i = 0; i < n; ++i) joints.row(i) = rest_as[i].topRightCorner<3, 1>().transpose();
  joints.row(n) = (rest_as[n - 1].topRightCorner<3, 1>() + rest_as[n - 1].block<3, 1>(0, 1) * length[n - 1]).transpose();
  return joints;
}

Eigen::VectorXd ChainRest::joint_parameters() const {
  if (even_joints) return Eigen::VectorXd::LinSpaced(bone_count() + 1, 0.0, 1.0);
  const Points3 joints = joints_as();
  Eigen::VectorXd s(joints.rows());
  s(0) = 0.0;
  for (Eigen::Index j = 1; j < joints.rows(); ++j) s(j) = s(j - 1) + (joints.row(j) - joints.row(j - 1)).norm();
  if (!(s(s.size() - 1) > 0.0)) throw std::invalid_argument("the chain has no length");
  return s / s(s.size() - 1);
}

void local_channels(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                    InheritScale inherit, const Mat4& pose_as, Vec3* location, Quat* rotation, Vec3* scale) {
  // offs_bone: the bone's rest frame in its parent's rest frame (head offset included).
  const Mat4 offs = parent_rest_as.inverse() * rest_as;
  // Location: the bone's channel translation is mapped through the full parent transform.
  const Mat4 loc_mat = parent_pose_as * offs;
  Mat3 rotscale = loc_mat.topLeftCorner<3, 3>();
  if (inherit == InheritScale::kNone) {
    rotscale = normalized_columns(parent_pose_as.topLeftCorner<3, 3>()) * offs.topLeftCorner<3, 3>();
  }
  const Mat3 basis = rotscale.inverse() * pose_as.topLeftCorner<3, 3>();
  *location = loc_mat.inverse().topLeftCorner<3, 3>() * (pose_as.topRightCorner<3, 1>() - loc_mat.topRightCorner<3, 1>());
  // Blender's mat3_to_rot_size: column lengths are the scale, normalised columns the rotation.
  Vec3 size(basis.col(0).norm(), basis.col(1).norm(), basis.col(2).norm());
  Mat3 rot = normalized_columns(basis);
  if (rot.determinant() < 0.0) {
    rot = -rot;
    size = -size;
  }
  // Re-orthonormalise (rounding) before taking the quaternion.
  const Eigen::JacobiSVD<Mat3> svd(rot, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *rotation = Quat(svd.matrixU() * svd.matrixV().transpose()).normalized();
  *scale = size;
}

ChainPose solve_chain(const ChainRest& chain, const Mat4& world_from_armature, const Camera& camera,
                      const Points2& targets_vp) {
  chain.validate();
  const int n = chain.bone_count();
  if (targets_vp.rows() != n + 1) throw std::invalid_argument("one target per joint is needed");
  const Mat4 armature_from_world = world_from_armature.inverse();
  const Mat3 armature_from_world_lin = armature_from_world.topLeftCorner<3, 3>();
  const Points3 rest_joints_as = chain.joints_as();

  ChainPose pose;
  pose.rotation_as.resize(n);
  pose.stretch.resize(n);
  pose.joints_as.resize(n + 1, 3);
  pose.location.resize(n);
  pose.rotation.resize(n);
  pose.scale.resize(n);

  // Root: on the ray through z_0, at its rest depth.
  const Vec3 rest_head_ws = transform_point(world_from_armature, rest_joints_as.row(0).transpose());
  const Vec3 head_ws = camera.unproject_ws(targets_vp.row(0).transpose(), camera.depth(rest_head_ws));
  Vec3 joint_as = transform_point(armature_from_world, head_ws);
  pose.joints_as.row(0) = joint_as.transpose();

  const Vec3 eye_as = transform_point(armature_from_world, camera.world_from_camera.topRightCorner<3, 1>());
  Vec3 unused_origin, view_dir_ws;
  camera.ray_ws(Vec2::Zero(), &unused_origin, &view_dir_ws);
  const Vec3 view_dir_as = (armature_from_world_lin * view_dir_ws).normalized();

  // The orientation each bone would have if it did not turn itself: its parent's turn carried down.
  // For the root, as Blender does in NONE mode: the parent's pose with its scale taken out, then
  // the root's rest relative to the parent's rest. (FULL mode under an unevenly scaled parent was
  // refused by validate().)
  Mat3 carried = normalized_columns(chain.root_parent_pose_as.topLeftCorner<3, 3>()) *
                 chain.root_parent_rest_as.topLeftCorner<3, 3>().inverse() * chain.rest_as[0].topLeftCorner<3, 3>();

  for (int i = 0; i < n; ++i) {
    const Mat3 rest_rot = chain.rest_as[i].topLeftCorner<3, 3>();
    if (i > 0) {
      carried = pose.rotation_as[i - 1].toRotationMatrix() * chain.rest_as[i - 1].topLeftCorner<3, 3>().transpose() * rest_rot;
    }
    // The bone's segment (head to next joint) as it lies before this bone turns.
    const Vec3 segment = carried * rest_rot.transpose() * (rest_joints_as.row(i + 1) - rest_joints_as.row(i)).transpose();
    // Axis: the viewing ray through the bone's head.
    const Vec3 axis = camera.orthographic ? view_dir_as : Vec3((joint_as - eye_as).normalized());
    // The target ray, in armature space (an affine map keeps rays rays).
    Vec3 origin_ws, dir_ws;
    camera.ray_ws(targets_vp.row(i + 1).transpose(), &origin_ws, &dir_ws);
    const Vec3 ray_origin = transform_point(armature_from_world, origin_ws);
    const Vec3 ray_dir = armature_from_world_lin * dir_ws;

    // Work in the plane that holds the axis line and the target ray: coordinates along the axis
    // (a) and across it towards the target (u).
    const double p = segment.dot(axis);
    const Vec3 across = segment - p * axis;
    const double q = across.norm();
    const Vec3 w = ray_origin - joint_as;
    Vec3 v = w - w.dot(axis) * axis;
    if (v.norm() <= 1e-12 * (w.norm() + 1.0)) v = ray_dir - ray_dir.dot(axis) * axis;
    bool ok = q > 1e-9 * segment.norm() && v.norm() > 1e-12 * (ray_dir.norm() + w.norm());
    double stretch = 1.0;
    Quat turn = Quat::Identity();
    if (ok) {
      const Vec3 u = v.normalized();
      const double r_a = ray_dir.dot(axis), r_u = ray_dir.dot(u), w_a = w.dot(axis), w_u = w.dot(u);
      // s (p, q) = (w_a, w_u) + lambda (r_a, r_u): the turned, stretched segment meets the ray.
      const double det = q * r_a - p * r_u;
      stretch = std::abs(det) > 1e-15 ? (r_a * w_u - r_u * w_a) / det : -1.0;
      ok = std::isfinite(stretch) && stretch > 1e-6 && stretch < 1e6;
      if (ok) {
        const Vec3 from = across / q;
        const double angle = std::atan2(from.cross(u).dot(axis), from.dot(u));
        turn = Quat(Eigen::AngleAxisd(angle, axis));
      } else {
        stretch = 1.0;
      }
    }
    if (!ok) ++pose.fallbacks;  // seen end-on or out of reach: the bone keeps its carried pose
    pose.rotation_as[i] = Quat(turn.toRotationMatrix() * carried).normalized();
    pose.stretch[i] = stretch;
    joint_as = joint_as + stretch * (turn * segment);
    pose.joints_as.row(i + 1) = joint_as.transpose();
  }

  // Local channels, root to tip.
  Mat4 parent_pose = chain.root_parent_pose_as, parent_rest = chain.root_parent_rest_as;
  for (int i = 0; i < n; ++i) {
    const Mat3 linear = pose.rotation_as[i].toRotationMatrix() * Vec3(1.0, pose.stretch[i], 1.0).asDiagonal();
    const Mat4 pose_as = affine(linear, pose.joints_as.row(i).transpose());
    local_channels(parent_pose, parent_rest, chain.rest_as[i], chain.inherit_scale[i], pose_as, &pose.location[i],
                   &pose.rotation[i], &pose.scale[i]);
    parent_pose = pose_as;
    parent_rest = chain.rest_as[i];
  }
  return pose;
}

}  // namespace sts
