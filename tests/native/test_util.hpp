// Helpers shared by the core's GoogleTest suites: recorded strokes, seeded random rigid motions,
// Blender-like bone rest matrices, chains and cameras.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "spacetime_sketch/bake.hpp"
#include "spacetime_sketch/chain.hpp"
#include "spacetime_sketch/geometry.hpp"

namespace sts::test {

// ---------------------------------------------------------------------------------------------
// Recorded strokes (tests/data/strokes/*.json). Only "position" (N x 3) and "delta_time" (N) are
// read, by a tiny reader that collects the numbers of one top-level array.

struct RecordedStroke {
  Eigen::MatrixXd position;  // N x 3
  Eigen::VectorXd delta_time;
};

// All numbers inside the array that follows "key": in text, in order (nesting flattened).
inline std::vector<double> json_numbers_of(const std::string& text, const std::string& key) {
  const std::string quoted = "\"" + key + "\"";
  const size_t at = text.find(quoted);
  if (at == std::string::npos) throw std::runtime_error("key not found: " + key);
  size_t i = text.find('[', at + quoted.size());
  if (i == std::string::npos) throw std::runtime_error("no array after key: " + key);
  std::vector<double> out;
  int depth = 0;
  for (; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '[') {
      ++depth;
    } else if (c == ']') {
      if (--depth == 0) return out;
    } else if (c == '-' || c == '+' || c == '.' || (c >= '0' && c <= '9')) {
      char* end = nullptr;
      out.push_back(std::strtod(text.c_str() + i, &end));
      i = static_cast<size_t>(end - text.c_str()) - 1;
    }
  }
  throw std::runtime_error("unterminated array: " + key);
}

inline RecordedStroke load_stroke(const std::string& name) {
  const std::string path = std::string(STS_TEST_DATA) + "/strokes/" + name + ".json";
  std::ifstream file(path);
  if (!file) throw std::runtime_error("cannot open " + path);
  std::stringstream buffer;
  buffer << file.rdbuf();
  const std::string text = buffer.str();
  const std::vector<double> pos = json_numbers_of(text, "position");
  const std::vector<double> dt = json_numbers_of(text, "delta_time");
  if (pos.size() != 3 * dt.size()) throw std::runtime_error("position and delta_time differ in size: " + path);
  RecordedStroke s;
  const auto n = static_cast<Eigen::Index>(dt.size());
  s.position.resize(n, 3);
  s.delta_time.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (int k = 0; k < 3; ++k) s.position(j, k) = pos[static_cast<size_t>(3 * j + k)];
    s.delta_time(j) = dt[static_cast<size_t>(j)];
  }
  return s;
}

inline const std::vector<std::string>& recorded_stroke_names() {
  static const std::vector<std::string> names{"arc_steady",   "arc_bursty",    "hops2_steady",
                                              "hops2_bursty", "loops2_steady", "loops2_bursty"};
  return names;
}

// How clean_timing times a recorded stroke: by its pen, except where bursts hold more than half of
// the drawing's time (step 7), timed by arc length: arc_bursty (its bursts hold 59% of its time)
// and hops2_bursty (87%); loops2_bursty's hold 47%.
inline TimingSource recorded_timing_source(const std::string& name) {
  return (name == "arc_bursty" || name == "hops2_bursty") ? TimingSource::kArcLength : TimingSource::kPen;
}

// Cumulative arc length of the rows of points.
inline Eigen::VectorXd cumulative_arc(const Eigen::MatrixXd& points) {
  Eigen::VectorXd arc(points.rows());
  arc(0) = 0.0;
  for (Eigen::Index j = 1; j < points.rows(); ++j) arc(j) = arc(j - 1) + (points.row(j) - points.row(j - 1)).norm();
  return arc;
}

// ---------------------------------------------------------------------------------------------
// Transforms.

inline Vec3 transform_point(const Mat4& m, const Vec3& p) { return (m * p.homogeneous()).head<3>(); }

inline Mat4 affine(const Mat3& linear, const Vec3& translation) {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = linear;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

inline Mat4 translation(const Vec3& t) { return affine(Mat3::Identity(), t); }

inline Quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
}

inline Vec3 random_vec(std::mt19937& rng, double lo, double hi) {
  std::uniform_real_distribution<double> d(lo, hi);
  return Vec3(d(rng), d(rng), d(rng));
}

inline double random_scalar(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

inline Mat4 random_rigid(std::mt19937& rng, double reach = 5.0) {
  return affine(random_rotation(rng).toRotationMatrix(), random_vec(rng, -reach, reach));
}

// A camera at eye looking at target (the camera's -Z towards it), +Y roughly along up.
inline Camera look_at(const Vec3& eye, const Vec3& target, const Vec3& up, bool orthographic) {
  const Vec3 back = (eye - target).normalized();  // camera +Z
  const Vec3 right = up.cross(back).normalized();
  const Vec3 cam_up = back.cross(right);
  Mat3 r;
  r.col(0) = right;
  r.col(1) = cam_up;
  r.col(2) = back;
  Camera c;
  c.world_from_camera = affine(r, eye);
  c.orthographic = orthographic;
  return c;
}

// ---------------------------------------------------------------------------------------------
// Bones.

// Blender's vec_roll_to_mat3_normalized: the rotation taking +Y to nor (the shortest one), then
// turned by roll about nor.
inline Mat3 vec_roll_to_mat3(const Vec3& nor_in, double roll) {
  const Vec3 nor = nor_in.normalized();
  const double x = nor.x(), y = nor.y(), z = nor.z();
  double theta = 1.0 + y;
  const double theta_alt = x * x + z * z;
  Mat3 b;
  if (theta > 1.0e-5 || theta_alt > 2.5e-4) {
    if (theta <= 1.0e-5) theta = theta_alt * 0.5 + theta_alt * theta_alt * 0.125;
    // Columns: X, Y = nor, Z.
    b.col(0) << 1.0 - x * x / theta, -x, -x * z / theta;
    b.col(1) << x, y, z;
    b.col(2) << -x * z / theta, -z, 1.0 - z * z / theta;
  } else {
    b = Vec3(-1.0, -1.0, 1.0).asDiagonal();
  }
  return Eigen::AngleAxisd(roll, nor).toRotationMatrix() * b;
}

// Bone.matrix_local of a bone from head to tail with the given roll (armature space).
inline Mat4 bone_matrix_local(const Vec3& head, const Vec3& tail, double roll) {
  return affine(vec_roll_to_mat3(tail - head, roll), head);
}

// A connected chain through joints (#(n + 1) rows) with the given rolls (#n). The root inherits
// FULL scale from its (absent) parent; the children do not inherit scale, as solve_chain needs.
inline ChainRest make_chain(const Points3& joints, const std::vector<double>& rolls) {
  ChainRest chain;
  const Eigen::Index n = joints.rows() - 1;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec3 head = joints.row(i).transpose(), tail = joints.row(i + 1).transpose();
    chain.rest_as.push_back(bone_matrix_local(head, tail, rolls[static_cast<size_t>(i)]));
    chain.length.push_back((tail - head).norm());
    chain.inherit_scale.push_back(i == 0 ? InheritScale::kFull : InheritScale::kNone);
  }
  return chain;
}

// n + 1 joints on a gently bending line in the armature's XZ plane with some Y (depth for a
// camera on -Y) wobble, starting at origin, about total_length long.
inline Points3 wavy_joints(int n, const Vec3& origin, double total_length, std::mt19937& rng) {
  Points3 joints(n + 1, 3);
  joints.row(0) = origin.transpose();
  const double seg = total_length / n;
  double angle = random_scalar(rng, -0.3, 0.3);
  for (int i = 1; i <= n; ++i) {
    angle += random_scalar(rng, -0.5, 0.5);
    const double len = seg * random_scalar(rng, 0.7, 1.3);
    const Vec3 dir = Vec3(std::cos(angle), random_scalar(rng, -0.4, 0.4), std::sin(angle)).normalized();
    joints.row(i) = joints.row(i - 1) + len * dir.transpose();
  }
  return joints;
}

inline std::vector<double> random_rolls(int n, std::mt19937& rng) {
  std::vector<double> r;
  for (int i = 0; i < n; ++i) r.push_back(random_scalar(rng, -3.1, 3.1));
  return r;
}

// Blender's pose of a bone from its local channels (BKE_bone_parent_transform_calc_from_matrices
// and _apply, inherited rotation, local location), written out independently of the core:
//   FULL: pose = parent_pose * parent_rest^-1 * rest * T(loc) R(q) S(scale)
//   NONE: the 3x3 part uses the parent's pose with its columns normalised; the translation uses
//         the full parent pose: head = parent_pose * parent_rest^-1 * rest * loc.
inline Mat3 columns_normalised(const Mat3& m) {
  Mat3 r;
  for (int k = 0; k < 3; ++k) r.col(k) = m.col(k).normalized();
  return r;
}

inline Mat4 blender_pose(const Mat4& parent_pose, const Mat4& parent_rest, const Mat4& rest, InheritScale inherit,
                         const Vec3& loc, const Quat& q, const Vec3& scale) {
  const Mat4 offs = parent_rest.inverse() * rest;
  const Mat3 rs = q.normalized().toRotationMatrix() * scale.asDiagonal();
  const Mat4 full = parent_pose * offs;
  Mat4 out = Mat4::Identity();
  if (inherit == InheritScale::kFull) {
    out = full * affine(rs, loc);
  } else {
    out.topLeftCorner<3, 3>() = columns_normalised(parent_pose.topLeftCorner<3, 3>()) * offs.topLeftCorner<3, 3>() * rs;
    out.topRightCorner<3, 1>() = transform_point(full, loc);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Assertions.

inline ::testing::AssertionResult near_vec(const Eigen::Ref<const Eigen::VectorXd>& actual,
                                           const Eigen::Ref<const Eigen::VectorXd>& expected, double tol) {
  if (actual.size() != expected.size()) return ::testing::AssertionFailure() << "sizes differ";
  const double err = (actual - expected).cwiseAbs().maxCoeff();
  if (err <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max |difference| " << err << " > " << tol
                                       << "\n actual:   " << actual.transpose()
                                       << "\n expected: " << expected.transpose();
}

inline ::testing::AssertionResult near_mat(const Eigen::MatrixXd& actual, const Eigen::MatrixXd& expected, double tol) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    return ::testing::AssertionFailure() << "shapes differ";
  }
  const double err = (actual - expected).cwiseAbs().maxCoeff();
  if (err <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max |difference| " << err << " > " << tol << "\nactual:\n"
                                       << actual << "\nexpected:\n"
                                       << expected;
}

// Quaternions equal up to sign.
inline ::testing::AssertionResult same_rotation(const Quat& a, const Quat& b, double tol) {
  const double d = std::min((a.coeffs() - b.coeffs()).norm(), (a.coeffs() + b.coeffs()).norm());
  if (d <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "quaternions differ by " << d << ": (" << a.coeffs().transpose() << ") vs ("
                                       << b.coeffs().transpose() << ") [x y z w]";
}

// ---------------------------------------------------------------------------------------------
// Bake inputs.

// A bake of one space-time curve: the stroke (world space) and its pen times (or none) on a chain,
// seen through the given cameras (one per frame).
inline BakeInput curve_input(Points3 stroke_ws, Eigen::VectorXd delta_time, ChainRest chain, std::vector<Camera> cameras,
                             BehaviorChoice behavior = BehaviorChoice::kAuto) {
  BakeInput in;
  CurveBase curve;
  curve.stroke_ws = std::move(stroke_ws);
  curve.delta_time = std::move(delta_time);
  curve.behavior = behavior;
  in.base = std::move(curve);
  in.rig.chain = std::move(chain);
  in.rig.cameras = std::move(cameras);
  return in;
}

inline const CurveBase& curve_of(const BakeInput& in) { return std::get<CurveBase>(in.base); }
inline CurveBase& curve_of(BakeInput& in) { return std::get<CurveBase>(in.base); }

}  // namespace sts::test
