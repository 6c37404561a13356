#include "spacetime_sketch/chain.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace sts {

namespace {

Mat3 normalized_columns(const Mat3& m, Vec3* lengths = nullptr) {
  Mat3 r;
  for (int k = 0; k < 3; ++k) {
    const double len = m.col(k).norm();
    if (lengths) (*lengths)(k) = len;
    r.col(k) = len > 0.0 ? Vec3(m.col(k) * (1.0 / len)) : Vec3::Zero();
  }
  return r;
}

Vec3 column_lengths(const Mat3& m) { return Vec3(m.col(0).norm(), m.col(1).norm(), m.col(2).norm()); }

// Blender's mat4_to_size_fix_shear: the column lengths, rescaled so their product is the volume.
Vec3 size_fix_shear(const Mat3& m) {
  Vec3 size = column_lengths(m);
  const double volume = size.prod();
  if (volume != 0.0) size *= std::cbrt(std::abs(m.determinant() / volume));
  return size;
}

// Blender's orthogonalize_m4_stable(m, 1, normalize) on the 3x3 part: the Y column kept in
// direction, X and Z made orthogonal to it and to each other symmetrically, preserving the
// determinant unless normalize.
Mat3 orthogonalize_stable_y(Mat3 m, bool normalize) {
  // Columns already orthogonal (a parent turned and scaled along its axes, as a bake poses it):
  // nothing to straighten.
  const double tiny = 1e-14 * m.squaredNorm();
  const double d01 = m.col(0).dot(m.col(1)), d12 = m.col(1).dot(m.col(2));
  if (std::abs(d01) <= tiny && std::abs(d12) <= tiny && std::abs(m.col(0).dot(m.col(2))) <= tiny) {
    return normalize ? normalized_columns(m) : m;
  }
  Vec3 v1 = m.col(1), v2 = m.col(0), v3 = m.col(2);
  const double len_sq_v1 = v1.squaredNorm();
  if (len_sq_v1 > 0.0) {
    const double inv_len_sq_v1 = 1.0 / len_sq_v1;
    v2 -= v1 * (d01 * inv_len_sq_v1);  // d01 = v2 . v1, d12 = v3 . v1
    v3 -= v1 * (d12 * inv_len_sq_v1);
    if (normalize) v1 *= 1.0 / std::sqrt(len_sq_v1);
  }
  const double length_v2 = v2.norm(), length_v3 = v3.norm();
  Vec3 norm_v2 = length_v2 > 0.0 ? Vec3(v2 * (1.0 / length_v2)) : Vec3::Zero();
  Vec3 norm_v3 = length_v3 > 0.0 ? Vec3(v3 * (1.0 / length_v3)) : Vec3::Zero();
  const double cos_angle = norm_v2.dot(norm_v3);
  const double abs_cos_angle = std::abs(cos_angle);
  if (abs_cos_angle > 1e-4 && abs_cos_angle < 1.0 - 1.1920929e-07) {
    const double angle = std::acos(cos_angle);
    const double target_angle = angle + (std::numbers::pi / 2.0 - angle) / 2.0;
    norm_v2 -= norm_v3 * cos_angle;
    norm_v2 *= std::sin(target_angle) / norm_v2.norm();
    norm_v2 += norm_v3 * std::cos(target_angle);
    norm_v3 = norm_v2.cross(norm_v3).cross(norm_v2).normalized();
    if (!normalize) {
      const double scale_fac = std::sqrt(std::sin(angle));
      v2 = norm_v2 * (length_v2 * scale_fac);
      v3 = norm_v3 * (length_v3 * scale_fac);
    }
  }
  if (normalize) {
    v2 = norm_v2;
    v3 = norm_v3;
  }
  m.col(1) = v1;
  m.col(0) = v2;
  m.col(2) = v3;
  return m;
}

Vec3 transform_point(const Mat4& m, const Vec3& p) { return (m * p.homogeneous()).head<3>(); }

Vec3 stretch_scale(BoneStretch mode, double s) {
  if (mode == BoneStretch::kVolume) {
    const double k = 1.0 / std::sqrt(s);
    return Vec3(k, s, k);
  }
  return Vec3(1.0, s, 1.0);
}

// The closest rotation to m (m itself when its columns are orthogonal, as they are unless the bone
// inherits an uneven scale).
Quat orientation(const Mat3& m) {
  const Mat3 r = normalized_columns(m);
  if ((r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-12 && r.determinant() > 0.0) {
    return Quat(r).normalized();
  }
  const Eigen::JacobiSVD<Mat3> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 u = svd.matrixU();
  if ((u * svd.matrixV().transpose()).determinant() < 0.0) u.col(2) = -u.col(2);
  return Quat(u * svd.matrixV().transpose()).normalized();
}

bool flag(const std::vector<bool>& flags, int i, bool fallback) {
  return flags.empty() ? fallback : flags[static_cast<size_t>(i)];
}

}  // namespace

// ----- Blender's parent transform ----------------------------------------------------------------

Mat4 ParentTransform::apply(const Vec3& location, const Quat& rotation, const Vec3& scale) const {
  Mat4 out = Mat4::Identity();
  out.topLeftCorner<3, 3>() = (rotscale.topLeftCorner<3, 3>() * rotation.normalized().toRotationMatrix()) *
                              scale.cwiseProduct(post_scale).asDiagonal();
  out.topRightCorner<3, 1>() = loc.topLeftCorner<3, 3>() * location + loc.topRightCorner<3, 1>();
  return out;
}

namespace {

// Blender's parent transform as 3x3 parts and translations (the matrices are affine: no 4x4
// arithmetic). Its loc matrix is always the parent's pose times the rest offset (the pose alone
// without a local location): loc = [P offs_lin | P offs_t + P_t], or [P | P offs_t + P_t].
struct ParentRotscale {
  Mat3 lin;  // rotscale: parent space -> armature space
  Vec3 t;
  Vec3 post_scale = Vec3::Ones();
};

// parent_transform's rotscale and post scale, with the bone's rest offset from its parent
// (parent_rest^-1 rest: offs_lin, offs_t) given and the parent's pose as its 3x3 part and
// translation.
ParentRotscale parent_rotscale(const Mat3& parent_pose, const Vec3& parent_t, const Mat4& parent_rest_as,
                               const Mat3& offs_lin, const Vec3& offs_t, InheritScale inherit,
                               bool inherit_rotation) {
  ParentRotscale t;
  if (inherit_rotation && inherit == InheritScale::kFull) {  // the full transform
    t.lin = parent_pose * offs_lin;
    t.t = parent_pose * offs_t + parent_t;
    return t;
  }
  Mat3 lin;
  Vec3 translation;
  if (inherit_rotation) {
    lin = parent_pose;
    translation = parent_t;
    switch (inherit) {
      case InheritScale::kFull:
      case InheritScale::kFixShear:
        break;
      case InheritScale::kNone:
      case InheritScale::kAverage:
        lin = orthogonalize_stable_y(lin, true);
        break;
      case InheritScale::kAligned:
        lin = normalized_columns(orthogonalize_stable_y(lin, false), &t.post_scale);
        break;
      case InheritScale::kNoneLegacy:
        lin = normalized_columns(lin);
        break;
    }
  } else {
    lin = parent_rest_as.topLeftCorner<3, 3>();
    translation = parent_rest_as.topRightCorner<3, 1>();
    switch (inherit) {
      case InheritScale::kFull:
        lin *= column_lengths(parent_pose).asDiagonal();
        break;
      case InheritScale::kFixShear:
        lin *= size_fix_shear(parent_pose).asDiagonal();
        break;
      case InheritScale::kAligned:
        t.post_scale = size_fix_shear(parent_pose);
        break;
      case InheritScale::kNone:
      case InheritScale::kAverage:
      case InheritScale::kNoneLegacy:
        break;
    }
  }
  if (inherit == InheritScale::kAverage) lin *= std::cbrt(std::abs(parent_pose.determinant()));
  t.lin = lin * offs_lin;
  t.t = lin * offs_t + translation;
  if (inherit == InheritScale::kFixShear) t.lin = orthogonalize_stable_y(t.lin, false);
  return t;
}

Mat4 affine(const Mat3& lin, const Vec3& translation) {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = lin;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

ParentTransform parent_transform_offs(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& offs,
                                      InheritScale inherit, bool inherit_rotation, bool local_location) {
  const Mat3 parent_pose = parent_pose_as.topLeftCorner<3, 3>();
  const Vec3 parent_t = parent_pose_as.topRightCorner<3, 1>();
  const Mat3 offs_lin = offs.topLeftCorner<3, 3>();
  const Vec3 offs_t = offs.topRightCorner<3, 1>();
  const ParentRotscale r =
      parent_rotscale(parent_pose, parent_t, parent_rest_as, offs_lin, offs_t, inherit, inherit_rotation);
  ParentTransform t;
  t.rotscale = affine(r.lin, r.t);
  t.loc = affine(local_location ? Mat3(parent_pose * offs_lin) : parent_pose, parent_pose * offs_t + parent_t);
  t.post_scale = r.post_scale;
  return t;
}

Mat4 rest_offset(const Mat4& parent_rest_as, const Mat4& rest_as) {
  return Eigen::Affine3d(parent_rest_as).inverse(Eigen::Affine) * rest_as;
}

}  // namespace

ParentTransform parent_transform(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                                 InheritScale inherit, bool inherit_rotation, bool local_location) {
  return parent_transform_offs(parent_pose_as, parent_rest_as, rest_offset(parent_rest_as, rest_as), inherit,
                               inherit_rotation, local_location);
}

void local_channels(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                    InheritScale inherit, const Mat4& pose_as, Vec3* location, Quat* rotation, Vec3* scale,
                    bool inherit_rotation, bool local_location) {
  const ParentTransform t =
      parent_transform(parent_pose_as, parent_rest_as, rest_as, inherit, inherit_rotation, local_location);
  const Mat3 basis = t.rotscale.topLeftCorner<3, 3>().inverse() * pose_as.topLeftCorner<3, 3>() *
                     t.post_scale.cwiseInverse().asDiagonal();
  *location = transform_point(t.loc.inverse(), pose_as.topRightCorner<3, 1>());
  // Blender's mat3_to_rot_size: column lengths are the scale, normalised columns the rotation.
  Vec3 size;
  Mat3 rot = normalized_columns(basis, &size);
  if (rot.determinant() < 0.0) {
    rot = -rot;
    size = -size;
  }
  // Re-orthonormalise (rounding) before taking the quaternion.
  const Eigen::JacobiSVD<Mat3> svd(rot, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *rotation = Quat(svd.matrixU() * svd.matrixV().transpose()).normalized();
  *scale = size;
}

// ----- The body line -----------------------------------------------------------------------------

void ChainRest::validate() const {
  const auto n = rest_as.size();
  if (n == 0) throw std::invalid_argument("the body line has no bones");
  if (length.size() != n || inherit_scale.size() != n) throw std::invalid_argument("body line arrays differ in size");
  for (const auto* flags : {&inherit_rotation, &local_location, &connected}) {
    if (!flags->empty() && flags->size() != n) throw std::invalid_argument("body line flag arrays differ in size");
  }
  if (common < 0 || common >= static_cast<int>(n)) throw std::invalid_argument("the common ancestor is not on the line");
  if (!root_parent_pose_as.allFinite() || !root_parent_rest_as.allFinite() ||
      std::abs(root_parent_pose_as.topLeftCorner<3, 3>().determinant()) < 1e-15) {
    throw std::invalid_argument("the body line's parent bone has a degenerate (zero-scale) pose");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!rest_as[i].allFinite() || !std::isfinite(length[i])) {
      throw std::invalid_argument("a bone of the body line has a non-finite rest matrix or length");
    }
    if (!(length[i] > 0.0)) {
      std::ostringstream msg;
      msg << "bone " << i << " of the body line has zero length";
      throw std::invalid_argument(msg.str());
    }
  }
}

std::vector<ChainRest::JointRef> ChainRest::joint_refs() const {
  const int n = bone_count();
  const int c = common;
  std::vector<JointRef> refs;
  auto head_as = [&](int k) -> Vec3 { return rest_as[static_cast<size_t>(k)].topRightCorner<3, 1>(); };
  auto tail_as = [&](int k) -> Vec3 {
    const auto i = static_cast<size_t>(k);
    return rest_as[i].topRightCorner<3, 1>() + rest_as[i].block<3, 1>(0, 1) * length[i];
  };
  // The common ancestor's end that lies farther from where the other side attaches.
  auto far_end = [&](const Vec3& attach) -> JointRef {
    return {c, (attach - head_as(c)).squaredNorm() > (attach - tail_as(c)).squaredNorm() ? false : true};
  };
  if (c > 0) {
    refs.push_back({0, true});
    for (int k = 0; k < c; ++k) refs.push_back({k, false});
  }
  if (n == 1) {
    refs = {{0, false}, {0, true}};
  } else {
    if (c == 0) refs.push_back(far_end(head_as(1)));
    if (c == n - 1) refs.push_back(far_end(head_as(c - 1)));
  }
  for (int k = c + 1; k < n; ++k) refs.push_back({k, false});
  if (c < n - 1) refs.push_back({n - 1, true});
  // Merge coincident neighbours (a side attached at the common ancestor's head, say).
  double scale = 0.0;
  for (const double l : length) scale += l;
  std::vector<JointRef> merged;
  for (const JointRef& r : refs) {
    const Vec3 p = r.tail ? tail_as(r.bone) : head_as(r.bone);
    if (!merged.empty()) {
      const JointRef& q = merged.back();
      if ((p - (q.tail ? tail_as(q.bone) : head_as(q.bone))).norm() <= 1e-9 * scale) continue;
    }
    merged.push_back(r);
  }
  return merged;
}

Points3 ChainRest::joints_as() const {
  const std::vector<JointRef> refs = joint_refs();
  Points3 joints(static_cast<Eigen::Index>(refs.size()), 3);
  for (size_t j = 0; j < refs.size(); ++j) {
    const auto i = static_cast<size_t>(refs[j].bone);
    Vec3 p = rest_as[i].topRightCorner<3, 1>();
    if (refs[j].tail) p += rest_as[i].block<3, 1>(0, 1) * length[i];
    joints.row(static_cast<Eigen::Index>(j)) = p.transpose();
  }
  return joints;
}

Eigen::VectorXd ChainRest::joint_parameters() const {
  const Points3 joints = joints_as();
  if (joints.rows() < 2) throw std::invalid_argument("the body line has no length");
  if (even_joints) return Eigen::VectorXd::LinSpaced(joints.rows(), 0.0, 1.0);
  Eigen::VectorXd s(joints.rows());
  s(0) = 0.0;
  for (Eigen::Index j = 1; j < joints.rows(); ++j) s(j) = s(j - 1) + (joints.row(j) - joints.row(j - 1)).norm();
  if (!(s(s.size() - 1) > 0.0)) throw std::invalid_argument("the body line has no length");
  return s / s(s.size() - 1);
}

// ----- Solving -----------------------------------------------------------------------------------

namespace {

struct Turn {
  Quat rotation = Quat::Identity();  // in the bone's parent space
  double stretch = 1.0;
  bool ok = true;
  bool out_of_reach = false;
};

// Everything one frame's solve needs about the view, in armature space (worked out once per frame:
// the rays through the targets then cost a matrix-vector product each).
struct View {
  const Camera& camera;
  Mat4 world_from_armature;
  Mat4 armature_from_world;
  Vec3 eye_as;
  Vec3 view_dir_as;   // unit, the camera's -Z
  Mat3 camera_lin_as;  // the camera's axes (world_from_camera's 3x3) taken to armature space

  View(const Camera& cam, const Mat4& world_from_arm)
      : camera(cam), world_from_armature(world_from_arm), armature_from_world(world_from_arm.inverse()) {
    eye_as = transform_point(armature_from_world, camera.world_from_camera.topRightCorner<3, 1>());
    Vec3 unused_origin, view_dir_ws;
    camera.ray_ws(Vec2::Zero(), &unused_origin, &view_dir_ws);
    view_dir_as = (armature_from_world.topLeftCorner<3, 3>() * view_dir_ws).normalized();
    camera_lin_as = armature_from_world.topLeftCorner<3, 3>() * camera.world_from_camera.topLeftCorner<3, 3>();
  }
  // The viewing ray's direction through a point (armature space; unit for an orthographic camera,
  // else of any length: zero at the eye).
  Vec3 axis_at(const Vec3& p_as) const { return camera.orthographic ? view_dir_as : Vec3(p_as - eye_as); }
  // The ray of points that project to target_vp: its origin and direction (not unit), armature space.
  void target_ray(const Vec2& target_vp, Vec3* origin_as, Vec3* dir_as) const {
    if (camera.orthographic) {
      *origin_as = eye_as + camera_lin_as * Vec3(target_vp.x(), target_vp.y(), 0.0);
      *dir_as = view_dir_as;
    } else {
      *origin_as = eye_as;
      *dir_as = camera_lin_as * Vec3(target_vp.x(), target_vp.y(), -1.0);
    }
  }
  Vec3 on_ray_at_depth(const Vec2& target_vp, const Vec3& reference_as) const {
    const double depth = camera.depth(transform_point(world_from_armature, reference_as));
    return transform_point(armature_from_world, camera.unproject_ws(target_vp, depth));
  }
};

// Turns (and stretches, or in rigid mode turns in depth) the vector segment_l (length seg_len),
// hanging from origin_as, so that its end lands on the ray through target_vp. The work is done in
// the bone's parent space, where the segment's pose is rotscale * turn * stretch: rays stay rays
// there. to_parent = rotscale^-1 takes armature-space vectors there.
Turn solve_segment(const View& view, const Mat3& to_parent, const Vec3& origin_as, const Vec3& segment_l,
                   double seg_len, const Vec2& target_vp, bool rigid) {
  Turn out;
  Vec3 ray_origin_as, ray_dir_as;
  view.target_ray(target_vp, &ray_origin_as, &ray_dir_as);
  // The axis normalised (zero stays zero) by a square root and a reciprocal side by side.
  const Vec3 axis_raw = to_parent * view.axis_at(origin_as);
  const double axis_sq = axis_raw.squaredNorm();
  const Vec3 axis = axis_sq > 0.0 ? Vec3(axis_raw * (std::sqrt(axis_sq) * (1.0 / axis_sq))) : axis_raw;
  const Vec3 w = to_parent * (ray_origin_as - origin_as);
  const Vec3 ray_dir = to_parent * ray_dir_as;
  if (!(seg_len > 0.0) || !axis.allFinite() || !w.allFinite()) {
    out.ok = false;
    return out;
  }
  if (rigid) {
    // The ray's points at the segment's length from the origin: |w + lambda r|^2 = |segment|^2.
    const double a = ray_dir.squaredNorm(), b = 2.0 * w.dot(ray_dir), c = w.squaredNorm() - seg_len * seg_len;
    const double disc = b * b - 4.0 * a * c;
    Vec3 end;
    if (disc >= 0.0) {
      const double root = std::sqrt(disc);
      const Vec3 e1 = w + ray_dir * ((-b - root) / (2.0 * a)), e2 = w + ray_dir * ((-b + root) / (2.0 * a));
      // Of the two depths, the one nearer the carried segment's.
      const double carried = segment_l.dot(axis);
      end = std::abs(e1.dot(axis) - carried) <= std::abs(e2.dot(axis) - carried) ? e1 : e2;
    } else {
      out.out_of_reach = true;
      end = w - ray_dir * (w.dot(ray_dir) / a);
      end = end.normalized() * seg_len;
    }
    if (!end.allFinite() || end.norm() < 1e-12 * seg_len) {
      out.ok = false;
      return out;
    }
    out.rotation = Quat::FromTwoVectors(segment_l, end).normalized();
    return out;
  }
  // Work in the plane that holds the axis line and the target ray: coordinates along the axis (a)
  // and across it towards the target (u).
  const double p = segment_l.dot(axis);
  const Vec3 across = segment_l - p * axis;
  const double q = across.norm();
  Vec3 v = w - w.dot(axis) * axis;
  double v_len = v.norm();
  if (v_len <= 1e-12 * (w.norm() + 1.0)) {
    v = ray_dir - ray_dir.dot(axis) * axis;
    v_len = v.norm();
  }
  bool ok = q > 1e-9 * seg_len && v_len > 1e-12 * (ray_dir.norm() + w.norm());
  if (ok) {
    // u = v / |v| is the unit across the axis towards the target; the products below take v
    // itself (r_v = |v| r_u, w_v = |v| w_u), which spares dividing by |v|.
    const double r_a = ray_dir.dot(axis), r_v = ray_dir.dot(v), w_a = w.dot(axis), w_v = w.dot(v);
    // s (p, q) = (w_a, w_u) + lambda (r_a, r_u): the turned, stretched segment meets the ray.
    // det |v| with det = q r_a - p r_u, and the stretch (r_a w_u - r_u w_a) / det.
    const double det_v = q * r_a * v_len - p * r_v;
    const double stretch = std::abs(det_v) > 1e-15 * v_len ? (r_a * w_v - r_v * w_a) / det_v : -1.0;
    ok = std::isfinite(stretch) && stretch > 1e-6 && stretch < 1e6;
    if (ok) {
      // The turn about the axis taking the across part to u: its cosine and sine times q |v|
      // (|across| |v|: across and v lie across the axis).
      out.rotation = detail::turn_about(axis, across.dot(v), across.cross(v).dot(axis), q * v_len);
      out.stretch = stretch;
    }
  }
  out.ok = ok;
  return out;
}

// Whether a bone's segment (bone-local) runs mostly along the bone's Y: then the segment's stretch
// is the bone's scale channel (a segment across the bone, to an off-axis child, moves the child).
bool runs_along(const Vec3& segment_l) { return std::abs(segment_l.y()) >= std::hypot(segment_l.x(), segment_l.z()); }

}  // namespace

namespace {

// Whether orthogonalize_stable_y leaves p's columns as they are (orthogonal: the same test, on
// their sum of squares) and none of them is zero; then their reciprocal lengths. NONE (and
// AVERAGE) then take the columns normalised. False: Blender's general path.
inline bool straight_columns(const Mat3& p, Vec3* inv_l) {
  const double sq0 = p.col(0).squaredNorm(), sq1 = p.col(1).squaredNorm(), sq2 = p.col(2).squaredNorm();
  const double d01 = p.col(0).dot(p.col(1)), d12 = p.col(1).dot(p.col(2)), d02 = p.col(0).dot(p.col(2));
  const double tiny = 1e-14 * (sq0 + sq1 + sq2);
  if (!(std::abs(d01) <= tiny && std::abs(d12) <= tiny && std::abs(d02) <= tiny) ||
      !(sq0 > 0.0 && sq1 > 0.0 && sq2 > 0.0)) {
    return false;
  }
  *inv_l = Vec3(1.0 / std::sqrt(sq0), 1.0 / std::sqrt(sq1), 1.0 / std::sqrt(sq2));
  return true;
}

// The rotation matrix of the quaternion (w, x, y, z) normalised, as Eigen's toRotationMatrix of
// Quat::normalized() (to rounding): the normalisation folded into the factor 2 / |q|^2. A zero
// quaternion (which normalized() leaves zero) is no turn.
Mat3 unit_rotation_matrix(double w, double x, double y, double z) {
  const double n2 = w * w + x * x + y * y + z * z;
  const double k = n2 > 0.0 ? 2.0 / n2 : 0.0;
  const double tx = k * x, ty = k * y, tz = k * z;
  const double twx = tx * w, twy = ty * w, twz = tz * w;
  const double txx = tx * x, txy = ty * x, txz = tz * x;
  const double tyy = ty * y, tyz = tz * y, tzz = tz * z;
  Mat3 r;
  r << 1.0 - (tyy + tzz), txy - twz, txz + twy,
       txy + twz, 1.0 - (txx + tzz), tyz - twx,
       txz - twy, tyz + twx, 1.0 - (txx + tyy);
  return r;
}

}  // namespace

namespace detail {

Quat turn_about(const Vec3& axis, double c, double s) { return turn_about(axis, c, s, std::sqrt(c * c + s * s)); }

Quat turn_about(const Vec3& axis, double c, double s, double r) {
  // With r = |(c, s)| and the turn's angle t (cos t = c / r, sin t = s / r), both
  //   (r + c, s)              = 2 r cos(t/2) (cos t/2, sin t/2)   (used for c >= 0: no cancellation)
  //   sign(s) (s, r - c)      = 2 r |sin(t/2)| (cos t/2, sin t/2)  (c < 0: none near a half turn)
  // point along the half angle; normalised, they are the quaternion's w (>= 0) and sine part.
  // (Neither has length 0 for r > 0: r + c >= r, r - c > r.)
  if (!(r > 0.0) || !std::isfinite(r) || !std::isfinite(c) || !std::isfinite(s)) return Quat::Identity();
  double cos_part, sin_part;
  if (c >= 0.0) {
    cos_part = r + c;
    sin_part = s;
  } else {
    cos_part = std::abs(s);
    sin_part = std::copysign(r - c, s);
  }
  const double k = 1.0 / std::sqrt(cos_part * cos_part + sin_part * sin_part);
  const double h = sin_part * k;
  return Quat(cos_part * k, h * axis.x(), h * axis.y(), h * axis.z());
}

bool none_frame_fast(const Mat3& parent_pose, const Mat3& offs_lin, const Mat3& offs_lin_inverse, Mat3* rotscale,
                     Mat3* to_parent) {
  // The parent's pose P = N diag(l): N its columns normalised, l their lengths. Blender's NONE
  // takes rotscale = N offs (orthogonalize_stable_y leaves columns that are orthogonal as they are
  // and normalises them). Where N is orthonormal, N^-1 = N^T.
  const Mat3& p = parent_pose;
  const double sq0 = p.col(0).squaredNorm(), sq1 = p.col(1).squaredNorm(), sq2 = p.col(2).squaredNorm();
  const double d01 = p.col(0).dot(p.col(1)), d12 = p.col(1).dot(p.col(2)), d02 = p.col(0).dot(p.col(2));
  // orthogonalize_stable_y's test for columns left as they are, and a tighter one on the cosines
  // between columns so that N^T is N^-1 to within 1e-14 (else the general path).
  const double tiny = 1e-14 * (sq0 + sq1 + sq2);
  if (!(std::abs(d01) <= tiny && std::abs(d12) <= tiny && std::abs(d02) <= tiny)) return false;
  const double tight = 1e-28;
  if (!(sq0 > 0.0 && sq1 > 0.0 && sq2 > 0.0) || !(d01 * d01 <= tight * sq0 * sq1) ||
      !(d12 * d12 <= tight * sq1 * sq2) || !(d02 * d02 <= tight * sq0 * sq2)) {
    return false;
  }
  const Vec3 inv_l(1.0 / std::sqrt(sq0), 1.0 / std::sqrt(sq1), 1.0 / std::sqrt(sq2));
  const Mat3 n = p * inv_l.asDiagonal();
  *rotscale = n * offs_lin;
  *to_parent = offs_lin_inverse * n.transpose();
  return true;
}

}  // namespace detail

// A bone's parent transform as the solve uses it: Blender's rotscale matrix (parent space ->
// armature space) with its inverse, the post scale, and loc's translation. (loc's 3x3 part is the
// parent's pose times the rest offset, or the pose alone: the location channel is worked out from
// the parent's PoseInverse.)
struct ChainSolver::Frame {
  Mat3 rotscale;
  Mat3 to_parent;  // rotscale^-1: armature space -> parent space
  Vec3 loc_t;      // loc's translation: where a location channel of zero puts the head (armature space)
  Vec3 post_scale = Vec3::Ones();
  bool unit_post_scale = true;  // post_scale is (1, 1, 1)
};

namespace {

// A bone's pose (3x3 part P, armature space) inverted, from what the solve has at hand: P =
// rotscale R diag(d) (its parent's rotscale, its turn, its scale times the post scale), so P^-1 y =
// diag(1 / d) R^T rotscale^-1 y, without a general inverse. Or P^-1 given (R identity, d ones).
struct PoseInverse {
  Mat3 to_parent = Mat3::Identity();  // rotscale^-1
  Mat3 rotation = Mat3::Identity();   // R
  Vec3 inv_d = Vec3::Ones();          // 1 / d
  Vec3 apply(const Vec3& y_as) const { return inv_d.cwiseProduct(rotation.transpose() * (to_parent * y_as)); }
};

}  // namespace

ChainSolver::ChainSolver(ChainRest chain) : chain_(std::move(chain)) {
  chain_.validate();
  refs_ = chain_.joint_refs();
  const auto n = static_cast<size_t>(chain_.bone_count());
  const int c = chain_.common;
  head_joint_.assign(n, -1);
  tail_joint_.assign(n, -1);
  for (size_t j = 0; j < refs_.size(); ++j) {
    (refs_[j].tail ? tail_joint_ : head_joint_)[static_cast<size_t>(refs_[j].bone)] = static_cast<int>(j);
  }
  for (size_t i = 0; i < n; ++i) {
    rest_inverse_.push_back(Eigen::Affine3d(chain_.rest_as[i]).inverse(Eigen::Affine).matrix());
    const int p = chain_.parent_of(static_cast<int>(i));
    offs_.push_back(p < 0 ? rest_offset(chain_.root_parent_rest_as, chain_.rest_as[i])
                          : rest_offset(chain_.rest_as[static_cast<size_t>(p)], chain_.rest_as[i]));
  }
  for (size_t i = 0; i < n; ++i) {
    const int k = static_cast<int>(i);
    BoneRest b;
    b.offs_lin = offs_[i].topLeftCorner<3, 3>();
    b.offs_t = offs_[i].topRightCorner<3, 1>();
    b.offs_lin_inverse = b.offs_lin.inverse();
    b.inherit = chain_.inherit_scale[i];
    b.inherit_rotation = flag(chain_.inherit_rotation, k, true);
    b.local_location = flag(chain_.local_location, k, true);
    if (k != c) {
      // A side bone's segment: to the next bone's head, or at the line's end to its own tail.
      const int next = k + (k > c ? 1 : -1);
      const bool next_is_bone = next >= 0 && next < static_cast<int>(n);
      b.segment_l = next_is_bone
                        ? transform_point(rest_inverse_[i], chain_.rest_as[static_cast<size_t>(next)].topRightCorner<3, 1>())
                        : Vec3(chain_.length[i] * Vec3::UnitY());
      b.segment_joint = next_is_bone ? head_joint_[static_cast<size_t>(next)] : tail_joint_[i];
      b.segment_length = b.segment_l.norm();
      b.along = runs_along(b.segment_l);
    }
    bone_rest_.push_back(b);
  }
  set_root_parent_pose(chain_.root_parent_pose_as);
}

void ChainSolver::set_root_parent_pose(const Mat4& root_parent_pose_as) {
  chain_.root_parent_pose_as = root_parent_pose_as;
  root_parent_inverse_ = chain_.root_parent_pose_as.topLeftCorner<3, 3>().inverse();
  const ParentTransform root = parent_of(chain_.common, {});
  root_rotscale_ = root.rotscale.topLeftCorner<3, 3>();
  root_post_scale_ = root.post_scale;
  root_loc_lin_ = root.loc.topLeftCorner<3, 3>();
  root_loc_t_ = root.loc.topRightCorner<3, 1>();
}

ChainSolver::Frame ChainSolver::frame_of(int bone, const std::vector<Mat4>& pose_as) const {
  const int p = chain_.parent_of(bone);
  const Mat4& parent_pose_as = p < 0 ? chain_.root_parent_pose_as : pose_as[static_cast<size_t>(p)];
  const Mat4& parent_rest = p < 0 ? chain_.root_parent_rest_as : chain_.rest_as[static_cast<size_t>(p)];
  const Mat3 parent_pose = parent_pose_as.topLeftCorner<3, 3>();
  const Vec3 parent_t = parent_pose_as.topRightCorner<3, 1>();
  const BoneRest& b = bone_rest_[static_cast<size_t>(bone)];
  Frame f;
  f.loc_t = parent_pose * b.offs_t + parent_t;
  if (b.inherit == InheritScale::kNone && b.inherit_rotation &&
      detail::none_frame_fast(parent_pose, b.offs_lin, b.offs_lin_inverse, &f.rotscale, &f.to_parent)) {
    return f;  // post_scale (1, 1, 1)
  }
  const ParentRotscale r =
      parent_rotscale(parent_pose, parent_t, parent_rest, b.offs_lin, b.offs_t, b.inherit, b.inherit_rotation);
  f.rotscale = r.lin;
  f.to_parent = r.lin.inverse();
  f.post_scale = r.post_scale;
  f.unit_post_scale = (r.post_scale.array() == 1.0).all();
  return f;
}

ParentTransform ChainSolver::parent_of(int bone, const std::vector<Mat4>& pose_as) const {
  const auto i = static_cast<size_t>(bone);
  const int p = chain_.parent_of(bone);
  const Mat4& parent_pose = p < 0 ? chain_.root_parent_pose_as : pose_as[static_cast<size_t>(p)];
  const Mat4& parent_rest = p < 0 ? chain_.root_parent_rest_as : chain_.rest_as[static_cast<size_t>(p)];
  return parent_transform_offs(parent_pose, parent_rest, offs_[i], chain_.inherit_scale[i],
                               flag(chain_.inherit_rotation, bone, true), flag(chain_.local_location, bone, true));
}

ChainPose solve_chain(const ChainRest& chain, const Mat4& world_from_armature, const Camera& camera,
                      const Points2& targets_vp) {
  return ChainSolver(chain).solve(world_from_armature, camera, targets_vp);
}

void forward_kinematics(const ChainRest& chain, const std::vector<Vec3>& location, const std::vector<Quat>& rotation,
                        const std::vector<Vec3>& scale, std::vector<Mat4>* pose_as, Points3* joints_as) {
  ChainSolver(chain).forward_kinematics(location, rotation, scale, pose_as, joints_as);
}

ChainPose ChainSolver::solve(const Mat4& world_from_armature, const Camera& camera, const Points2& targets_vp) const {
  ChainPose pose;
  solve(world_from_armature, camera, targets_vp, &pose);
  return pose;
}

void ChainSolver::solve(const Mat4& world_from_armature, const Camera& camera, const Points2& targets_vp,
                        ChainPose* out, bool orientations) const {
  ChainPose& pose = *out;
  const ChainRest& chain = chain_;
  const int n = chain.bone_count();
  const int c = chain.common;
  const std::vector<ChainRest::JointRef>& refs = refs_;
  const auto joint_count = static_cast<Eigen::Index>(refs.size());
  if (targets_vp.rows() != joint_count) throw std::invalid_argument("one target per joint is needed");
  const View view(camera, world_from_armature);
  const bool rigid = chain.bone_stretch == BoneStretch::kRigid;
  const std::vector<int>& head_joint = head_joint_;
  auto rest_local = [&](int bone, const Vec3& p_as) -> Vec3 {
    return transform_point(rest_inverse_[static_cast<size_t>(bone)], p_as);
  };
  auto rest_head = [&](int bone) -> Vec3 { return chain.rest_as[static_cast<size_t>(bone)].topRightCorner<3, 1>(); };
  const Vec3 unit_y = Vec3::UnitY();

  // Every bone's entries are written below (finish_bone): no need to clear them.
  const auto nn = static_cast<size_t>(n);
  pose.fallbacks = pose.out_of_reach = 0;
  pose.pose_as.resize(nn);
  if (orientations) {
    pose.rotation_as.resize(nn);
  } else {
    pose.rotation_as.assign(nn, Quat::Identity());
  }
  pose.stretch.resize(nn);
  pose.location.resize(nn);
  pose.rotation.resize(nn);
  pose.scale.resize(nn);
  thread_local std::vector<Vec3> head_as;
  head_as.assign(nn, Vec3::Zero());
  // Each solved bone's pose inverted (for its children's locations); the root's parent's is fixed.
  thread_local std::vector<PoseInverse> pose_inverse;
  pose_inverse.resize(nn);
  PoseInverse root_parent_inverse;
  root_parent_inverse.to_parent = root_parent_inverse_;
  auto parent_inverse = [&](int k) -> const PoseInverse& {
    const int p = chain.parent_of(k);
    return p < 0 ? root_parent_inverse : pose_inverse[static_cast<size_t>(p)];
  };

  // The bone's scale channel: the segment's stretch along the bone's axis, when the segment runs
  // mostly along it.
  auto bone_scale = [&](const Turn& turn, bool along) {
    return rigid || !along ? Vec3::Ones() : stretch_scale(chain.bone_stretch, turn.stretch);
  };
  // Bone k's pose and channels: rotation = the turn's matrix, turned = rotscale * rotation
  // (armature space from the bone's rest frame before the scale), its head at head (armature space).
  auto finish_bone = [&](int k, const Frame& parent, const Turn& turn, const Vec3& scale, const Mat3& rotation,
                         const Mat3& turned, const Vec3& head) {
    const auto i = static_cast<size_t>(k);
    const BoneRest& b = bone_rest_[i];
    if (!turn.ok) ++pose.fallbacks;
    if (turn.out_of_reach) ++pose.out_of_reach;
    const Vec3 d = parent.unit_post_scale ? scale : Vec3(scale.cwiseProduct(parent.post_scale));
    const Mat3 lin = turned * d.asDiagonal();
    Mat4& m = pose.pose_as[i];
    m.topLeftCorner<3, 3>() = lin;
    m.topRightCorner<3, 1>() = head;
    m.row(3) << 0.0, 0.0, 0.0, 1.0;
    if (orientations) pose.rotation_as[i] = orientation(lin);
    pose.stretch[i] = turn.stretch;
    pose.rotation[i] = turn.rotation;
    pose.scale[i] = scale;
    // The location channel: loc^-1 (head - loc_t), loc = P offs_lin (P without a local location)
    // for the parent's pose P.
    const Vec3 in_parent = parent_inverse(k).apply(head - parent.loc_t);
    pose.location[i] = b.local_location ? Vec3(b.offs_lin_inverse * in_parent) : in_parent;
    head_as[i] = head;
    // This pose inverted, for the children: by its factors where d has no zero, else directly.
    PoseInverse& inverse = pose_inverse[i];
    if ((d.array() != 0.0).all() && d.allFinite()) {
      inverse.to_parent = parent.to_parent;
      inverse.rotation = rotation;
      inverse.inv_d = d.cwiseInverse();
    } else {
      inverse.to_parent = lin.inverse();
      inverse.rotation.setIdentity();
      inverse.inv_d.setOnes();
    }
  };

  // The common ancestor, from its two line points: where the sides attach, or its own ends.
  {
    const auto ci = static_cast<size_t>(c);
    const Frame parent = frame_of(c, pose.pose_as);
    // Where the parent carries a point of the bone's rest frame (the bone unturned, unscaled).
    auto carried = [&](const Vec3& p_l) -> Vec3 {
      return parent.rotscale * parent.post_scale.cwiseProduct(p_l) + parent.loc_t;
    };
    const double len = chain.length[ci];
    const double tiny = 1e-12 * len;
    // Points in the bone's rest frame, and their joint indices. A side that attaches where the
    // other does has no joint of its own (merged): both points are then that one joint.
    auto end_point = [&](const ChainRest::JointRef& r) { return r.tail ? Vec3(len * unit_y) : Vec3::Zero(); };
    Vec3 a_l = end_point(refs.front()), b_l = end_point(refs.back());
    int a_j = 0, b_j = static_cast<int>(joint_count) - 1;
    if (c > 0) {
      a_l = rest_local(c, rest_head(c - 1));
      a_j = head_joint[static_cast<size_t>(c - 1)];
    }
    if (c < n - 1) {
      b_l = rest_local(c, rest_head(c + 1));
      b_j = head_joint[static_cast<size_t>(c + 1)];
    }
    if (b_j < 0) b_j = a_j;
    if (a_j < 0) a_j = b_j;
    const bool free = !flag(chain.connected, c, false);
    // The pivot: the head when it is one of the points (the stretch then leaves it in place), else
    // the first point; a bone connected to its parent turns about its fixed head.
    const bool a_is_pivot = !(a_l.norm() > tiny && b_l.norm() <= tiny);
    Vec3 pivot_l = a_is_pivot ? a_l : b_l, end_l = a_is_pivot ? b_l : a_l;
    int pivot_j = a_is_pivot ? a_j : b_j, end_j = a_is_pivot ? b_j : a_j;
    // What each side's start is: 'p' the pivot, 'e' the segment's end, 'n' neither (it rides on
    // the bone: a connected bone whose head is not a line point pivots about the head instead).
    char a_role = a_is_pivot ? 'p' : 'e', b_role = a_is_pivot ? 'e' : 'p';
    if (!free && pivot_l.norm() > tiny) {
      end_l = pivot_l;
      end_j = pivot_j;
      pivot_l = Vec3::Zero();
      (a_is_pivot ? a_role : b_role) = 'e';
      (a_is_pivot ? b_role : a_role) = 'n';
    }
    const Vec3 pivot_as =
        free ? view.on_ray_at_depth(targets_vp.row(pivot_j).transpose(), carried(pivot_l)) : parent.loc_t;
    const Vec3 segment_l = parent.post_scale.cwiseProduct(end_l - pivot_l);
    Turn turn;
    if (a_j != b_j && segment_l.norm() > tiny) {
      turn = solve_segment(view, parent.to_parent, pivot_as, segment_l, segment_l.norm(),
                           targets_vp.row(end_j).transpose(), rigid);
    }
    const Vec3 scale = bone_scale(turn, runs_along(segment_l));
    const Mat3 rotation = turn.rotation.toRotationMatrix();
    const Mat3 turned = parent.rotscale * rotation;
    finish_bone(c, parent, turn, scale, rotation, turned,
                pivot_as - turned * scale.cwiseProduct(parent.post_scale).cwiseProduct(pivot_l));
    // Where the sides start (a side's first bone gets the location that puts its head there).
    const Vec3 end_as = pivot_as + turn.stretch * (turned * segment_l);
    auto start_of_side = [&](char role, const Vec3& point_l) -> Vec3 {
      return role == 'p' ? pivot_as : role == 'e' ? end_as : transform_point(pose.pose_as[ci], point_l);
    };
    if (c > 0) head_as[static_cast<size_t>(c - 1)] = start_of_side(a_role, a_l);
    if (c < n - 1) head_as[static_cast<size_t>(c + 1)] = start_of_side(b_role, b_l);
  }

  // Outward along each side: every bone turns about the viewing ray through its head.
  auto solve_side = [&](int first, int step) {
    for (int k = first; k >= 0 && k < n; k += step) {
      const auto i = static_cast<size_t>(k);
      const BoneRest& b = bone_rest_[i];
      const Frame parent = frame_of(k, pose.pose_as);
      const Vec3 head = head_as[i];
      // The segment as the parent's post scale leaves it (bone-local).
      const bool unit = parent.unit_post_scale;
      const Vec3 segment_l = unit ? b.segment_l : Vec3(parent.post_scale.cwiseProduct(b.segment_l));
      const double seg_len = unit ? b.segment_length : segment_l.norm();
      Turn turn;
      if (b.segment_joint >= 0 && seg_len > 1e-12 * chain.length[i]) {
        turn = solve_segment(view, parent.to_parent, head, segment_l, seg_len,
                             targets_vp.row(b.segment_joint).transpose(), rigid);
      }
      const Vec3 scale = bone_scale(turn, unit ? b.along : runs_along(segment_l));
      const Mat3 rotation = turn.rotation.toRotationMatrix();
      const Mat3 turned = parent.rotscale * rotation;
      finish_bone(k, parent, turn, scale, rotation, turned, head);
      const int next = k + step;
      if (next >= 0 && next < n) {
        // The next head where the turned, stretched segment ends (its location puts it there).
        head_as[static_cast<size_t>(next)] = head + turn.stretch * (turned * segment_l);
      }
    }
  };
  solve_side(c + 1, +1);
  solve_side(c - 1, -1);

  pose.joints_as.resize(joint_count, 3);
  for (Eigen::Index j = 0; j < joint_count; ++j) {
    const ChainRest::JointRef& r = refs[static_cast<size_t>(j)];
    const auto i = static_cast<size_t>(r.bone);
    pose.joints_as.row(j) =
        (r.tail ? transform_point(pose.pose_as[i], chain.length[i] * unit_y) : head_as[i]).transpose();
  }
}

void ChainSolver::forward_kinematics(const std::vector<Vec3>& location, const std::vector<Quat>& rotation,
                                     const std::vector<Vec3>& scale, std::vector<Mat4>* pose_as,
                                     Points3* joints_as) const {
  const int n = chain_.bone_count();
  const int c = chain_.common;
  pose_as->assign(static_cast<size_t>(n), Mat4::Identity());
  auto pose_bone = [&](int k) {
    const auto i = static_cast<size_t>(k);
    (*pose_as)[i] = parent_of(k, *pose_as).apply(location[i], rotation[i], scale[i]);
  };
  pose_bone(c);
  for (int k = c + 1; k < n; ++k) pose_bone(k);
  for (int k = c - 1; k >= 0; --k) pose_bone(k);
  joints_as->resize(static_cast<Eigen::Index>(refs_.size()), 3);
  for (size_t j = 0; j < refs_.size(); ++j) {
    const auto i = static_cast<size_t>(refs_[j].bone);
    const Vec3 local = refs_[j].tail ? Vec3(0.0, chain_.length[i], 0.0) : Vec3::Zero();
    joints_as->row(static_cast<Eigen::Index>(j)) = transform_point((*pose_as)[i], local).transpose();
  }
}

void ChainSolver::forward_kinematics(const double* channels, std::vector<BonePose>* poses_out,
                                     Points3* joints_as) const {
  const int n = chain_.bone_count();
  const int c = chain_.common;
  std::vector<BonePose>& poses = *poses_out;
  poses.resize(static_cast<size_t>(n));
  // PoseBone.matrix = rotscale R diag(scale * post_scale), its translation loc * location; loc =
  // [P offs_lin | P offs_t + P_t] for the parent's pose P (P alone without a local location).
  // What depends on the bone's channels alone is worked out first, so that little waits for the
  // parent: the chain's poses follow one another.
  {
    const double* ch = channels + 10 * static_cast<Eigen::Index>(c);
    BonePose& out = poses[static_cast<size_t>(c)];
    out.lin.noalias() = root_rotscale_ * unit_rotation_matrix(ch[0], ch[1], ch[2], ch[3]);
    out.lin *= Vec3(Vec3(ch[4], ch[5], ch[6]).cwiseProduct(root_post_scale_)).asDiagonal();
    out.t = root_loc_lin_ * Vec3(ch[7], ch[8], ch[9]) + root_loc_t_;
  }
  auto pose_bone = [&](int k, int p) {
    const auto i = static_cast<size_t>(k);
    const BoneRest& b = bone_rest_[i];
    const double* ch = channels + 10 * static_cast<Eigen::Index>(k);
    const Mat3 turn = unit_rotation_matrix(ch[0], ch[1], ch[2], ch[3]);
    const Vec3 scale(ch[4], ch[5], ch[6]), location(ch[7], ch[8], ch[9]);
    const Vec3 v = (b.local_location ? Vec3(b.offs_lin * location) : location) + b.offs_t;
    const BonePose& parent = poses[static_cast<size_t>(p)];
    const Mat3& pp = parent.lin;
    BonePose& out = poses[i];
    out.t.noalias() = pp * v;
    out.t += parent.t;
    if (b.inherit_rotation && (b.inherit == InheritScale::kFull || b.inherit == InheritScale::kNone)) {
      // offs_lin R diag(scale), then the parent's part: FULL's rotscale P offs_lin, or NONE's
      // N offs_lin with N = P diag(1 / |columns|) where Blender leaves P's columns as they are.
      Mat3 own;
      own.noalias() = b.offs_lin * turn;
      own *= scale.asDiagonal();
      Vec3 inv_l;
      if (b.inherit == InheritScale::kFull) {
        out.lin.noalias() = pp * own;
        return;
      }
      if (straight_columns(pp, &inv_l)) {
        const Mat3 scaled_rows = inv_l.asDiagonal() * own;
        out.lin.noalias() = pp * scaled_rows;
        return;
      }
    }
    const ParentRotscale r = parent_rotscale(pp, parent.t, chain_.rest_as[static_cast<size_t>(p)], b.offs_lin,
                                             b.offs_t, b.inherit, b.inherit_rotation);
    out.lin.noalias() = r.lin * turn;
    out.lin *= Vec3(scale.cwiseProduct(r.post_scale)).asDiagonal();
  };
  for (int k = c + 1; k < n; ++k) pose_bone(k, k - 1);
  for (int k = c - 1; k >= 0; --k) pose_bone(k, k + 1);
  joints_as->resize(static_cast<Eigen::Index>(refs_.size()), 3);
  for (size_t j = 0; j < refs_.size(); ++j) {
    const auto i = static_cast<size_t>(refs_[j].bone);
    const BonePose& pose = poses[i];
    joints_as->row(static_cast<Eigen::Index>(j)) =
        (refs_[j].tail ? Vec3(pose.t + pose.lin.col(1) * chain_.length[i]) : pose.t).transpose();
  }
}

}  // namespace sts
