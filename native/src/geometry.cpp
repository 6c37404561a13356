#include "spacetime_sketch/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <utility>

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

namespace {

// The point at t of the centripetal Catmull-Rom piece from p1 (knot t1) to p2 (t2), with its
// neighbours p0 (t0) and p3 (t3): the Barry-Goldman pyramid.
Vec2 catmull_rom(const Vec2& p0, const Vec2& p1, const Vec2& p2, const Vec2& p3, double t0, double t1, double t2,
                 double t3, double t) {
  const Vec2 a1 = ((t1 - t) * p0 + (t - t0) * p1) / (t1 - t0);
  const Vec2 a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1);
  const Vec2 a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2);
  const Vec2 b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0);
  const Vec2 b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1);
  return ((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1);
}

// The angle in [0, pi] between two directions (0 when either has no length).
double turn_between(const Vec2& a, const Vec2& b) {
  const double cross = a.x() * b.y() - a.y() * b.x(), dot = a.dot(b);
  return (cross == 0.0 && dot == 0.0) ? 0.0 : std::abs(std::atan2(cross, dot));
}

}  // namespace

std::vector<Eigen::Index> sharp_turns(const Polyline2& polyline, double min_turn) {
  const Points2& p = polyline.points();
  const Eigen::Index n = p.rows();
  std::vector<Eigen::Index> out;
  // Each run of coincident samples turns between the distinct samples around it.
  for (Eigen::Index first = 0; first < n;) {
    Eigen::Index last = first;
    while (last + 1 < n && p.row(last + 1) == p.row(first)) ++last;
    if (first > 0 && last + 1 < n) {
      const Vec2 in = (p.row(first) - p.row(first - 1)).transpose(), out_dir = (p.row(last + 1) - p.row(last)).transpose();
      if (turn_between(in, out_dir) > min_turn) {
        for (Eigen::Index j = first; j <= last; ++j) out.push_back(j);
      }
    }
    first = last + 1;
  }
  return out;
}

Polyline2 smooth_polyline(const Polyline2& polyline, const std::vector<Eigen::Index>& given_corners, double max_turn,
                          double corner_turn) {
  if (!(max_turn > 0.0)) throw std::invalid_argument("the largest turn of a piece must be > 0");
  if (!(corner_turn > 0.0)) throw std::invalid_argument("the turn of a corner must be > 0");
  std::vector<Eigen::Index> corners = given_corners;
  if (corner_turn < std::numbers::pi) {
    const std::vector<Eigen::Index> sharp = sharp_turns(polyline, corner_turn);
    corners.insert(corners.end(), sharp.begin(), sharp.end());
  }
  const Points2& p = polyline.points();
  const Eigen::VectorXd& u = polyline.parameters();
  const Eigen::Index n = p.rows();
  const auto point = [&](Eigen::Index j) { return Vec2(p.row(j).transpose()); };
  // Runs of coincident samples: first[j] is the first sample at j's position, last[j] the last.
  std::vector<Eigen::Index> first(static_cast<size_t>(n)), last(static_cast<size_t>(n));
  for (Eigen::Index j = 0; j < n; ++j) {
    first[static_cast<size_t>(j)] = (j > 0 && point(j) == point(j - 1)) ? first[static_cast<size_t>(j - 1)] : j;
  }
  for (Eigen::Index j = n - 1; j >= 0; --j) {
    last[static_cast<size_t>(j)] = (j + 1 < n && point(j) == point(j + 1)) ? last[static_cast<size_t>(j + 1)] : j;
  }
  std::vector<bool> corner(static_cast<size_t>(n), false);
  for (const Eigen::Index c : corners) {
    if (c < 0 || c >= n) continue;
    for (Eigen::Index j = first[static_cast<size_t>(c)]; j <= last[static_cast<size_t>(c)]; ++j) corner[static_cast<size_t>(j)] = true;
  }
  // The distinct samples before and after sample j's position (-1: none, or a corner there).
  const auto before = [&](Eigen::Index j) -> Eigen::Index {
    const Eigen::Index k = first[static_cast<size_t>(j)] - 1;
    return (k < 0 || corner[static_cast<size_t>(j)]) ? -1 : k;
  };
  const auto after = [&](Eigen::Index j) -> Eigen::Index {
    const Eigen::Index k = last[static_cast<size_t>(j)] + 1;
    return (k >= n || corner[static_cast<size_t>(j)]) ? -1 : k;
  };
  // The turn of the polyline at each sample (0 at ends and corners: the curve keeps those).
  const auto turn_at = [&](Eigen::Index j) {
    const Eigen::Index a = before(j), b = after(j);
    return (a < 0 || b < 0) ? 0.0 : turn_between(point(j) - point(a), point(b) - point(j));
  };

  // Slopes du/da at the samples over the polyline's arc length a: Fritsch-Carlson (Brodlie's
  // weighted harmonic mean of the neighbouring segments' slopes), one-sided at the ends and next to
  // pauses, 0 where u turns flat.
  std::vector<double> knot(static_cast<size_t>(n), 0.0);
  for (Eigen::Index j = 1; j < n; ++j) knot[static_cast<size_t>(j)] = knot[static_cast<size_t>(j - 1)] + (point(j) - point(j - 1)).norm();
  const auto slopes_over = [&](const std::vector<double>& knot) {
    const auto secant = [&](Eigen::Index j) {  // segment j to j + 1: its length and slope
      const double h = knot[static_cast<size_t>(j + 1)] - knot[static_cast<size_t>(j)];
      return std::pair{h, h > 0.0 ? (u(j + 1) - u(j)) / h : 0.0};
    };
    std::vector<double> slope(static_cast<size_t>(n), 0.0);
    for (Eigen::Index j = 0; j < n; ++j) {
      const auto [h0, d0] = j > 0 ? secant(j - 1) : std::pair{0.0, 0.0};
      const auto [h1, d1] = j + 1 < n ? secant(j) : std::pair{0.0, 0.0};
      double d = 0.0;
      if (h0 > 0.0 && h1 > 0.0) {
        if (d0 > 0.0 && d1 > 0.0) {
          const double w0 = 2.0 * h1 + h0, w1 = h1 + 2.0 * h0;
          d = (w0 + w1) / (w0 / d0 + w1 / d1);
        }
      } else if (h0 > 0.0) {
        d = d0;
      } else if (h1 > 0.0) {
        d = d1;
      }
      slope[static_cast<size_t>(j)] = d;
    }
    return slope;
  };
  // (Over the polyline's arc length to choose the pieces; over the curve's, below, for u.)
  std::vector<double> slope = slopes_over(knot);

  // Long segments between short ones (a drawing tool's simplification leaves a straight run of the
  // drawing as one long segment between short ones): a Catmull-Rom piece leaves a sample along the
  // tangent its short neighbour gives, and over a long segment that tangent carries the curve far
  // off the chord (2-3% of the body on a stroke simplified as Blender 5.2 does). So the curve turns
  // within the shorter of the two segments at each sample: where a segment is more than
  // kLongSegment times that length, a point on its chord at that distance from the sample stands
  // in for its far end as the sample's neighbour (both neighbours then lie at one distance: the
  // tangent bisects the turn), and the curve runs straight along the chord between such points.
  // Only where the plain piece strays from the chord by more than kLongSegmentStray of the
  // stroke's length: a densely sampled stroke whose spacing jumps (a steady pen's events) keeps
  // its plain curve, which strays by far less.
  constexpr double kLongSegment = 2.0;
  constexpr double kLongSegmentStray = 5e-4;
  std::vector<double> reach(static_cast<size_t>(n), 0.0);  // the shorter segment at each sample; 0: no turn
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::Index a = before(j), b = after(j);
    if (a >= 0 && b >= 0) reach[static_cast<size_t>(j)] = std::min((point(j) - point(a)).norm(), (point(b) - point(j)).norm());
  }
  // How far the plain Catmull-Rom piece of segment i strays from its chord (sampled).
  const auto strays = [&](Eigen::Index i) {
    const Vec2 p1 = point(i), p2 = point(i + 1);
    const Eigen::Index a = before(i), b = after(i + 1);
    const Vec2 p0 = a >= 0 ? point(a) : Vec2(2.0 * p1 - p2);
    const Vec2 p3 = b >= 0 ? point(b) : Vec2(2.0 * p2 - p1);
    const double t0 = 0.0, t1 = t0 + std::sqrt((p1 - p0).norm()), t2 = t1 + std::sqrt((p2 - p1).norm()),
                 t3 = t2 + std::sqrt((p3 - p2).norm());
    const Vec2 d = (p2 - p1).normalized();
    double worst = 0.0;
    for (int q = 1; q < 16; ++q) {
      const Vec2 c = catmull_rom(p0, p1, p2, p3, t0, t1, t2, t3, t1 + (t2 - t1) * double(q) / 16.0) - p1;
      worst = std::max(worst, std::abs(d.x() * c.y() - d.y() * c.x()));
    }
    return worst;
  };
  const double stray_allowed = kLongSegmentStray * knot.back();
  // Each segment's points on the curve's skeleton: its start, the points standing in on its chord
  // (none, one or two), its end.
  const auto skeleton_of = [&](Eigen::Index i) {
    std::vector<Vec2> nodes{point(i)};
    const Vec2 p1 = point(i), p2 = point(i + 1);
    const double h = (p2 - p1).norm();
    if (h > 0.0 && strays(i) > stray_allowed) {
      const double r1 = reach[static_cast<size_t>(i)], r2 = reach[static_cast<size_t>(i + 1)];
      if (r1 > 0.0 && h > kLongSegment * r1) nodes.push_back(p1 + (p2 - p1) * (r1 / h));
      if (r2 > 0.0 && h > kLongSegment * r2) nodes.push_back(p2 - (p2 - p1) * (r2 / h));
    }
    nodes.push_back(p2);
    return nodes;
  };
  std::vector<std::vector<Vec2>> skeleton;
  skeleton.reserve(static_cast<size_t>(n - 1));
  for (Eigen::Index i = 0; i + 1 < n; ++i) skeleton.push_back(skeleton_of(i));
  // The curve's points: each segment cut into enough pieces that each turns by about max_turn or
  // less and that u, linear along each piece, follows its cubic (a piece per eighth of the change
  // of slope across the segment).
  std::vector<Vec2> pts;
  std::vector<Eigen::Index> sample_at;  // where each sample lands in pts
  pts.reserve(static_cast<size_t>(4 * n));
  for (Eigen::Index i = 0; i + 1 < n; ++i) {
    sample_at.push_back(static_cast<Eigen::Index>(pts.size()));
    const Vec2 p1 = point(i), p2 = point(i + 1);
    pts.push_back(p1);
    if (p1 == p2) continue;  // a pause: nothing between
    const double h = knot[static_cast<size_t>(i + 1)] - knot[static_cast<size_t>(i)], du = u(i + 1) - u(i);
    const double bend = du > 0.0 ? std::max(std::abs(h * slope[static_cast<size_t>(i)] - du),
                                            std::abs(h * slope[static_cast<size_t>(i + 1)] - du)) / du
                                 : 0.0;
    // Pieces enough that the rate of u changes by at most a tenth from a piece at either end of
    // the segment to its end (the cubic's derivative d(x) over the fraction x: d(0) = m0, d(1) = m1).
    const double m0 = h * slope[static_cast<size_t>(i)], m1 = h * slope[static_cast<size_t>(i + 1)];
    const double change = (m0 > 0.0 && m1 > 0.0) ? std::max(std::abs(6.0 * du - 4.0 * m0 - 2.0 * m1) / m0,
                                                            std::abs(-6.0 * du + 2.0 * m0 + 4.0 * m1) / m1)
                                                  : 8.0 * bend;
    const double for_u = std::max(8.0 * bend, change / 0.1);  // pieces over the whole segment, for u
    // The skeleton: this segment's nodes, with the neighbours beyond its ends (the node next to the
    // sample on the segment before and after; beyond an end or a corner: mirrored, so the piece
    // leaves along its chord).
    const std::vector<Vec2>& nodes = skeleton[static_cast<size_t>(i)];
    const Eigen::Index a = before(i), b = after(i + 1);
    const Vec2 before_p1 = a >= 0 ? skeleton[static_cast<size_t>(a)].end()[-2] : Vec2(2.0 * p1 - nodes[1]);
    const Vec2 after_p2 = b >= 0 ? skeleton[static_cast<size_t>(last[static_cast<size_t>(i + 1)])][1]
                                 : Vec2(2.0 * p2 - nodes[nodes.size() - 2]);
    for (size_t k = 0; k + 1 < nodes.size(); ++k) {
      const Vec2 q1 = nodes[k], q2 = nodes[k + 1];
      const Vec2 q0 = k > 0 ? nodes[k - 1] : before_p1;
      const Vec2 q3 = k + 2 < nodes.size() ? nodes[k + 2] : after_p2;
      if (k > 0) pts.push_back(q1);
      const double turn1 = k == 0 ? turn_at(i) : 0.0, turn2 = k + 2 == nodes.size() ? turn_at(i + 1) : 0.0;
      const double wanted = std::max(0.5 * (turn1 + turn2) / max_turn, for_u * (q2 - q1).norm() / h);
      int pieces = static_cast<int>(std::clamp(std::ceil(wanted), 1.0, 64.0));
      if (pieces == 1) continue;
      const double t0 = 0.0, t1 = t0 + std::sqrt((q1 - q0).norm()), t2 = t1 + std::sqrt((q2 - q1).norm()),
                   t3 = t2 + std::sqrt((q3 - q2).norm());
      // The estimate from the polyline's turns is short where neighbouring segments differ much in
      // length (the curve bends more on the short side): twice the pieces until each turns little.
      std::vector<Vec2> inner;
      for (;;) {
        inner.assign(1, q1);
        for (int q = 1; q < pieces; ++q) {
          inner.push_back(catmull_rom(q0, q1, q2, q3, t0, t1, t2, t3, t1 + (t2 - t1) * double(q) / pieces));
        }
        inner.push_back(q2);
        double worst = 0.0;
        for (size_t q = 1; q + 1 < inner.size(); ++q) {
          worst = std::max(worst, turn_between(inner[q] - inner[q - 1], inner[q + 1] - inner[q]));
        }
        if (worst <= 1.5 * max_turn || pieces >= 512) break;
        pieces *= 2;
      }
      pts.insert(pts.end(), inner.begin() + 1, inner.end() - 1);
    }
  }
  sample_at.push_back(static_cast<Eigen::Index>(pts.size()));
  pts.push_back(point(n - 1));

  // u along each segment: the cubic Hermite of the fraction of the segment's arc length along the
  // curve, with the slopes above (monotone: Fritsch-Carlson's condition holds for any scale).
  const auto m = static_cast<Eigen::Index>(pts.size());
  Points2 out(m, 2);
  Eigen::VectorXd out_u(m);
  for (Eigen::Index i = 0; i + 1 < n; ++i) {
    const Eigen::Index begin = sample_at[static_cast<size_t>(i)], end = sample_at[static_cast<size_t>(i + 1)];
    const double h = knot[static_cast<size_t>(i + 1)] - knot[static_cast<size_t>(i)];
    const double m0 = h * slope[static_cast<size_t>(i)], m1 = h * slope[static_cast<size_t>(i + 1)];
    std::vector<double> along(static_cast<size_t>(end - begin + 1), 0.0);  // arc from the segment's start
    for (Eigen::Index j = begin + 1; j <= end; ++j) {
      along[static_cast<size_t>(j - begin)] =
          along[static_cast<size_t>(j - begin - 1)] + (pts[static_cast<size_t>(j)] - pts[static_cast<size_t>(j - 1)]).norm();
    }
    const double total = along.back();
    for (Eigen::Index j = begin; j < end; ++j) {
      out.row(j) = pts[static_cast<size_t>(j)].transpose();
      if (j == begin || !(total > 0.0)) {
        out_u(j) = u(i);
        continue;
      }
      const double x = along[static_cast<size_t>(j - begin)] / total, x2 = x * x, x3 = x2 * x;
      const double v = (2.0 * x3 - 3.0 * x2 + 1.0) * u(i) + (x3 - 2.0 * x2 + x) * m0 + (3.0 * x2 - 2.0 * x3) * u(i + 1) +
                       (x3 - x2) * m1;
      out_u(j) = std::clamp(v, u(i), u(i + 1));  // rounding only: the cubic is monotone
    }
  }
  out.row(m - 1) = point(n - 1).transpose();
  out_u(m - 1) = u(n - 1);
  return Polyline2(std::move(out), std::move(out_u));
}

}  // namespace sts
