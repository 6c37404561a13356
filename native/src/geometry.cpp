#include "spacetime_sketch/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sts {

Vec2 Camera::project_vp(const Vec3& point_ws) const {
  const Vec3 p_cs = (world_from_camera.inverse() * point_ws.homogeneous()).head<3>();
  if (orthographic) return p_cs.head<2>();
  if (!(-p_cs.z() > 1e-12)) {
    throw std::invalid_argument("a point lies at or behind the camera's plane, so it cannot be projected");
  }
  return p_cs.head<2>() / -p_cs.z();
}

double Camera::depth(const Vec3& point_ws) const {
  return -(world_from_camera.inverse() * point_ws.homogeneous()).z();
}

void Camera::ray_ws(const Vec2& point_vp, Vec3* origin_ws, Vec3* direction_ws) const {
  const Mat3 rot = world_from_camera.topLeftCorner<3, 3>();
  const Vec3 eye_ws = world_from_camera.topRightCorner<3, 1>();
  if (orthographic) {
    *origin_ws = eye_ws + rot * Vec3(point_vp.x(), point_vp.y(), 0.0);
    *direction_ws = (rot * Vec3(0.0, 0.0, -1.0)).normalized();
  } else {
    *origin_ws = eye_ws;
    *direction_ws = (rot * Vec3(point_vp.x(), point_vp.y(), -1.0)).normalized();
  }
}

Vec3 Camera::unproject_ws(const Vec2& point_vp, double depth) const {
  const Vec3 p_cs = orthographic ? Vec3(point_vp.x(), point_vp.y(), -depth)
                                 : Vec3(point_vp.x() * depth, point_vp.y() * depth, -depth);
  return (world_from_camera * p_cs.homogeneous()).head<3>();
}

Polyline2::Polyline2(Points2 points, Eigen::VectorXd u) : points_(std::move(points)), u_(std::move(u)) {
  if (points_.rows() < 2) throw std::invalid_argument("a polyline needs at least 2 points");
  if (u_.size() != points_.rows()) throw std::invalid_argument("a polyline needs one parameter per point");
  for (Eigen::Index j = 1; j < u_.size(); ++j) {
    if (!(u_(j) >= u_(j - 1))) throw std::invalid_argument("polyline parameters must not decrease");
  }
  if (!(u_(u_.size() - 1) > u_(0))) throw std::invalid_argument("polyline parameters span no range");
}

Vec2 Polyline2::at(double u) const {
  if (std::isnan(u)) throw std::invalid_argument("a polyline parameter is NaN");
  const Eigen::Index n = u_.size();
  if (u <= u_(0)) return points_.row(0).transpose();
  if (u >= u_(n - 1)) return points_.row(n - 1).transpose();
  // First sample with parameter > u; the segment [j-1, j] holds u.
  const double* begin = u_.data();
  const Eigen::Index j = std::upper_bound(begin, begin + n, u) - begin;
  const double u0 = u_(j - 1), u1 = u_(j);
  const double f = u1 > u0 ? (u - u0) / (u1 - u0) : 1.0;
  return ((1.0 - f) * points_.row(j - 1) + f * points_.row(j)).transpose();
}

Points2 Polyline2::at_increasing(const Eigen::VectorXd& u) const {
  const Eigen::Index n = u_.size();
  Points2 out(u.size(), 2);
  if (u.size() == 0) return out;
  if (std::isnan(u(0))) throw std::invalid_argument("a polyline parameter is NaN");
  // Start where at() would, then walk forward.
  Eigen::Index j = std::upper_bound(u_.data(), u_.data() + n, u(0)) - u_.data();
  for (Eigen::Index k = 0; k < u.size(); ++k) {
    const double v = u(k);
    if (std::isnan(v) || (k > 0 && v < u(k - 1))) throw std::invalid_argument("at_increasing needs non-decreasing parameters");
    if (v <= u_(0)) {
      out.row(k) = points_.row(0);
      continue;
    }
    if (v >= u_(n - 1)) {
      out.row(k) = points_.row(n - 1);
      continue;
    }
    while (j < n && u_(j) <= v) ++j;  // first sample with parameter > v
    const double u0 = u_(j - 1), u1 = u_(j);
    const double f = u1 > u0 ? (v - u0) / (u1 - u0) : 1.0;
    out.row(k) = (1.0 - f) * points_.row(j - 1) + f * points_.row(j);
  }
  return out;
}

double Polyline2::length() const {
  double len = 0.0;
  for (Eigen::Index j = 1; j < points_.rows(); ++j) len += (points_.row(j) - points_.row(j - 1)).norm();
  return len;
}

}  // namespace sts
