#include "spacetime_sketch/space_time_curve.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sts {

namespace {

// Arc-length access to a stroke given by samples with parameters u.
class ArcStroke {
 public:
  explicit ArcStroke(const Polyline2& stroke) : stroke_(stroke) {
    const Points2& p = stroke.points();
    arc_.resize(p.rows());
    arc_(0) = 0.0;
    for (Eigen::Index j = 1; j < p.rows(); ++j) arc_(j) = arc_(j - 1) + (p.row(j) - p.row(j - 1)).norm();
  }
  double length() const { return arc_(arc_.size() - 1); }
  // Arc length at parameter u (u may repeat: the first sample of a run of equal u).
  double arc_at(double u) const {
    const Eigen::VectorXd& us = stroke_.parameters();
    const Eigen::Index n = us.size();
    if (u <= us(0)) return 0.0;
    if (u >= us(n - 1)) return length();
    const Eigen::Index j = std::upper_bound(us.data(), us.data() + n, u) - us.data();
    const double du = us(j) - us(j - 1);
    return du > 0.0 ? arc_(j - 1) + (arc_(j) - arc_(j - 1)) * (u - us(j - 1)) / du : arc_(j);
  }
  Vec2 point_at_arc(double a) const {
    const Points2& p = stroke_.points();
    const Eigen::Index n = p.rows();
    a = std::clamp(a, 0.0, length());
    Eigen::Index j = std::upper_bound(arc_.data(), arc_.data() + n, a) - arc_.data();
    j = std::clamp<Eigen::Index>(j, 1, n - 1);
    const double seg = arc_(j) - arc_(j - 1);
    const double f = seg > 0.0 ? (a - arc_(j - 1)) / seg : 1.0;
    return ((1.0 - f) * p.row(j - 1) + f * p.row(j)).transpose();
  }
  // The top of the stroke between parameters u0 and u1 (a hop drawn between two contacts): the
  // point halfway along, by arc length, the stretch of samples that lie at least 90% as far from
  // the chord c(u0) c(u1) as the farthest one. (The farthest sample alone is ill-defined on a
  // flat top: samples far apart along it differ in height by a hair.) c((u0 + u1) / 2) when no
  // sample lies between.
  Vec2 top_between(double u0, double u1) const {
    const Vec2 a = point_at_arc(arc_at(u0)), b = point_at_arc(arc_at(u1));
    const Vec2 d = b - a;
    const double len = d.norm();
    const Eigen::VectorXd& us = stroke_.parameters();
    const Points2& p = stroke_.points();
    const auto offset = [&](Eigen::Index j) {
      const Vec2 q = p.row(j).transpose() - a;
      return len > 0.0 ? std::abs(d.x() * q.y() - d.y() * q.x()) / len : q.norm();
    };
    double farthest = -1.0;
    for (Eigen::Index j = 0; j < p.rows(); ++j) {
      if (us(j) > u0 && us(j) < u1) farthest = std::max(farthest, offset(j));
    }
    if (farthest < 0.0) return point_at_arc(arc_at(0.5 * (u0 + u1)));
    double first = -1.0, last = -1.0;
    for (Eigen::Index j = 0; j < p.rows(); ++j) {
      if (us(j) > u0 && us(j) < u1 && offset(j) >= 0.9 * farthest) {
        if (first < 0.0) first = arc_(j);
        last = arc_(j);
      }
    }
    return point_at_arc(0.5 * (first + last));
  }
  // Unit direction of the chord from c(u) to the point `reach` further along (reach < 0: back).
  Vec2 direction(double u, double reach) const {
    const double a = arc_at(u);
    const Vec2 d = point_at_arc(a + reach) - point_at_arc(a);
    if (d.norm() > 0.0) return d.normalized();
    return Vec2(reach > 0 ? 1.0 : -1.0, 0.0);  // at an end of the stroke, reaching beyond it
  }

 private:
  const Polyline2& stroke_;
  Eigen::VectorXd arc_;
};

// A fixed straight line of the given length from base along dir: a key line.
DloaPtr straight_key(const Vec2& base, const Vec2& dir, double length) {
  Points2 p(2, 2);
  p.row(0) = base.transpose();
  p.row(1) = (base + length * dir).transpose();
  return std::make_shared<KeyframedDloa>(std::vector<KeyLine>{{0.0, p}});
}

// The centre of mass of a straight line of that length from base along dir.
Vec2 straight_centre(const Vec2& base, const Vec2& dir, double length) { return base + 0.5 * length * dir; }

// Quadratic through (t0, p0), ((t0 + t1) / 2, pm), (t1, p1).
std::function<Vec2(double)> parabola(double t0, double t1, Vec2 p0, Vec2 pm, Vec2 p1) {
  return [=](double t) {
    const double x = t1 > t0 ? (t - t0) / (t1 - t0) : 0.0;  // 0 .. 1
    const double l0 = 2.0 * (x - 0.5) * (x - 1.0), lm = -4.0 * x * (x - 1.0), l1 = 2.0 * x * (x - 0.5);
    return Vec2(l0 * p0 + lm * pm + l1 * p1);
  };
}

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

double time_at_parameter(double u, double body_ratio) {
  // The inverse of PathFollowing::window(0.5, t, b) = u.
  return std::clamp((u - 0.5 * body_ratio) / (1.0 - body_ratio), 0.0, 1.0);
}

SpaceTimeCurve build_space_time_curve(const Polyline2& stroke_vp, double b, const SpaceTimeCurveOptions& options,
                                      const std::optional<StrokeFeatures>& known, const Polyline2* drawn_vp) {
  if (!(options.contact_fraction > 0.0 && options.contact_fraction < 1.0)) {
    throw std::invalid_argument("the contact fraction must lie in (0, 1)");
  }
  SpaceTimeCurve out;
  DloaPtr dloa = std::make_shared<PathFollowingDloa>(stroke_vp, b, options.stretch);
  out.features = known ? *known : detect_features(stroke_vp, options.features);
  const ArcStroke arc(stroke_vp);
  const ArcStroke drawn(drawn_vp ? *drawn_vp : stroke_vp);  // where the hops' tops are found
  const double body = b * arc.length();  // the body's rest length in the view plane
  const double reach = 0.5 * body;       // key lines follow the stroke's direction over half a body

  // Which parts do what.
  std::vector<Part> parts;
  const double u0 = stroke_vp.parameters()(0), u1 = stroke_vp.parameters()(stroke_vp.size() - 1);
  switch (options.behavior) {
    case BehaviorChoice::kAuto:
      parts = out.features.parts;
      break;
    case BehaviorChoice::kPath:
      parts = {{Behavior::kPath, u0, u1}};
      break;
    case BehaviorChoice::kBounce:
      if (out.features.cusps.empty()) {
        throw std::invalid_argument("the stroke has no cusp (a sharp turn back, where the pen touches the ground) to bounce on");
      }
      parts = {{Behavior::kBounce, u0, u1}};
      break;
    case BehaviorChoice::kRoll: {
      if (out.features.loops.empty()) throw std::invalid_argument("the stroke has no loop to roll through");
      double at = u0;
      for (const Loop& loop : out.features.loops) {
        if (loop.u_enter > at) parts.push_back({Behavior::kPath, at, loop.u_enter});
        parts.push_back({Behavior::kRoll, loop.u_enter, loop.u_exit});
        at = loop.u_exit;
      }
      if (at < u1) parts.push_back({Behavior::kPath, at, u1});
      break;
    }
  }

  for (const Part& part : parts) {
    TimedPart timed{part.behavior, part.u_begin, part.u_end, time_at_parameter(part.u_begin, b),
                    time_at_parameter(part.u_end, b)};
    out.parts.push_back(timed);
    if (part.behavior == Behavior::kBounce) {
      // Take-off, contacts, landing: the hops' ends, with strictly increasing times.
      std::vector<double> ends{part.u_begin};
      for (const Cusp& cusp : out.features.cusps) {
        if (cusp.u > part.u_begin && cusp.u < part.u_end) ends.push_back(cusp.u);
      }
      ends.push_back(part.u_end);
      std::vector<double> u_at, t_at;
      for (double u : ends) {
        const double t = time_at_parameter(u, b);
        if (t_at.empty() || t > t_at.back() + 1e-9) {
          u_at.push_back(u);
          t_at.push_back(t);
        }
      }
      const size_t m = t_at.size();
      if (m < 2) continue;  // no time to hop in
      std::vector<double> duration(m);
      for (size_t j = 0; j < m; ++j) {
        const double before = j > 0 ? t_at[j] - t_at[j - 1] : kInf, after = j + 1 < m ? t_at[j + 1] - t_at[j] : kInf;
        duration[j] = options.contact_fraction * std::min(before, after);
      }
      // Key lines at each end of each hop.
      std::vector<Vec2> base(m), out_dir(m), in_dir(m);
      for (size_t j = 0; j < m; ++j) {
        base[j] = arc.point_at_arc(arc.arc_at(u_at[j]));
        out_dir[j] = arc.direction(u_at[j], reach);   // take-off: along the path leaving
        in_dir[j] = arc.direction(u_at[j], -reach);   // landing: back along the path arriving
      }
      for (size_t j = 0; j < m; ++j) {
        const bool first = j == 0, last = j + 1 == m;
        const double t = t_at[j], d = duration[j];
        DloaPtr stand;
        if (first) {
          stand = straight_key(base[j], out_dir[j], body);
        } else if (last) {
          stand = straight_key(base[j], in_dir[j], body);
        } else {
          stand = std::make_shared<BlendDloa>(straight_key(base[j], in_dir[j], body),
                                              straight_key(base[j], out_dir[j], body),
                                              Influence{t - 0.5 * d, t + 0.5 * d, kInf});
        }
        const double apex_before = first ? t - 1.5 * d : 0.5 * (t_at[j - 1] + t);
        const double apex_after = last ? t + 1.5 * d : 0.5 * (t + t_at[j + 1]);
        dloa = std::make_shared<BlendDloa>(dloa, stand, Influence{apex_before, t - 0.5 * d, apex_after, d});
        out.contacts.push_back({u_at[j], t, d, base[j]});
      }
      // Flight: the centre of mass on a parabola in time from its take-off position (the line
      // standing on the contact) through the drawn arc's apex, reached at mid-flight as a thrown
      // body's is, to its landing position: the drawn arc is the path the body's centre takes
      // (the paper's T(t) through c(u_0), c(u_air), c(u_3)). [R] c(u_air): the hop's top (see
      // ArcStroke::top_between), wherever the pen's speed put it in time, on the stroke as drawn:
      // a line through its samples has other samples, and where the band of the top starts and
      // ends moves with them (on a recorded stroke drawn in bursts, its samples up to a fifth of
      // the body apart at the top, the smoothed line's top lay 4.9% of the body beside the drawn
      // one).
      for (size_t j = 0; j + 1 < m; ++j) {
        const double f0 = t_at[j] + 0.5 * duration[j], f1 = t_at[j + 1] - 0.5 * duration[j + 1];
        if (!(f1 > f0)) continue;
        const Vec2 p0 = straight_centre(base[j], out_dir[j], body);
        const Vec2 p1 = straight_centre(base[j + 1], in_dir[j + 1], body);
        const Vec2 apex = drawn.top_between(u_at[j], u_at[j + 1]);
        dloa = std::make_shared<TrajectoryCorrection>(dloa, parabola(f0, f1, p0, apex, p1),
                                                      Influence{f0, f0, f1, f1 - f0});
      }
    } else if (part.behavior == Behavior::kRoll) {
      const double t_in = timed.t_begin, t_out = timed.t_end;
      if (!(t_out > t_in)) continue;
      const double ramp = 0.25 * (t_out - t_in);
      for (const auto& [u, t] : {std::pair{part.u_begin, t_in}, std::pair{part.u_end, t_out}}) {
        const Vec2 centre = arc.point_at_arc(arc.arc_at(u));
        const Vec2 along = (arc.point_at_arc(arc.arc_at(u) + reach) - arc.point_at_arc(arc.arc_at(u) - reach));
        const Vec2 dir = along.norm() > 0.0 ? Vec2(along.normalized()) : Vec2(1.0, 0.0);
        dloa = std::make_shared<BlendDloa>(dloa, straight_key(centre - 0.5 * body * dir, dir, body),
                                           Influence{t - ramp, t, t + ramp});
      }
      // Inside the loop the centre of mass stays on the stroke, at the window's centre.
      const auto on_stroke = [path = PathFollowing(stroke_vp, b)](double t) { return path.at(0.5, t); };
      dloa = std::make_shared<TrajectoryCorrection>(dloa, on_stroke, Influence{t_in - ramp, t_in, t_out + ramp, t_out - t_in});
    }
  }
  out.dloa = std::move(dloa);
  return out;
}

}  // namespace sts
