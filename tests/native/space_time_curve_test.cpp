// One stroke as a space-time curve: bouncing at cusps (contacts at the right times, the base on
// the contact point, off the stroke in flight), rolling through loops (a full turn), the
// automatic choice and forced behaviours, and robustness on seeded random strokes.
#include "spacetime_sketch/space_time_curve.hpp"
#include "spacetime_sketch/bake.hpp"
#include "spacetime_sketch/chain.hpp"
#include "spacetime_sketch/timing.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "test_util.hpp"

namespace sts {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::VectorXd even(int k) { return Eigen::VectorXd::LinSpaced(k, 0.0, 1.0); }

// `hops` parabolic hops of the given width and height, left to right, on the ground y = 0,
// sampled evenly in time (index parameter): the cusps are at the hops' ends.
struct Hops {
  Polyline2 stroke;
  std::vector<double> contact_u;  // interior contacts
  std::vector<Vec2> contact_point;
};
Hops hops(int count, double width, double height, int per_hop = 40) {
  const int n = count * per_hop + 1;
  Points2 p(n, 2);
  Hops h;
  for (int j = 0; j < n; ++j) {
    const int k = j / per_hop;
    const double x = double(j % per_hop) / per_hop;
    p.row(j) << width * (k + x), height * 4.0 * x * (1.0 - x);
    if (j % per_hop == 0 && j > 0 && j < n - 1) {
      h.contact_u.push_back(double(j) / (n - 1));
      h.contact_point.emplace_back(width * k, 0.0);
    }
  }
  h.stroke = Polyline2(p, Eigen::VectorXd::LinSpaced(n, 0.0, 1.0));
  return h;
}

// A path along y = 0 with one counter-clockwise loop of radius r in its middle.
Polyline2 looped(double r, int n = 400) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) {
    const double s = double(j) / (n - 1);
    if (s < 0.3) {
      p.row(j) << 10.0 * s / 0.3 - 10.0, 0.0;
    } else if (s > 0.7) {
      p.row(j) << 10.0 * (s - 0.7) / 0.3 + 0.5 * r, 0.0;
    } else {
      // A loop that starts at (0, 0) heading right and comes back round over the top.
      const double a = 2.0 * kPi * (s - 0.3) / 0.4;
      p.row(j) << r * std::sin(a) + 0.5 * r * (s - 0.3) / 0.4, r * (1.0 - std::cos(a));
    }
  }
  return Polyline2(p, Eigen::VectorXd::LinSpaced(n, 0.0, 1.0));
}

double chord_angle(const PolarLine& line) {
  const Points2 p = line.points();
  const Eigen::RowVector2d d = p.row(p.rows() - 1) - p.row(0);
  return std::atan2(d.y(), d.x());
}

TEST(Bounce, NDrawnHopsGiveContactsWithTheBaseOnThem) {
  for (int count : {2, 3, 5}) {
    const Hops h = hops(count, 6.0, 3.0);
    const double b = 0.05;
    const SpaceTimeCurve curve = build_space_time_curve(h.stroke, b);
    ASSERT_EQ(h.contact_u.size(), size_t(count - 1));
    // Interior contacts where the hops meet, plus take-off and landing at the bounce's ends.
    std::vector<Contact> interior;
    for (const Contact& c : curve.contacts) {
      if (c.t > 0.0 && c.t < 1.0 && c.u > 0.02 && c.u < 0.98) interior.push_back(c);
    }
    ASSERT_EQ(interior.size(), h.contact_u.size()) << count << " hops";
    for (size_t k = 0; k < interior.size(); ++k) {
      const Contact& c = interior[k];
      // The right time, within one frame of a 100-frame bake.
      EXPECT_NEAR(c.t, time_at_parameter(h.contact_u[k], b), 0.01) << count << " hops, contact " << k;
      EXPECT_LT((c.point - h.contact_point[k]).norm(), 0.05);
      // Throughout the contact the line's base stands on the contact point.
      for (double t = c.t - 0.45 * c.duration; t <= c.t + 0.45 * c.duration; t += 0.1 * c.duration) {
        EXPECT_LT((curve.dloa->at(t, even(9)).root - c.point).norm(), 1e-9) << "t " << t;
      }
    }
    // In flight the body leaves the stroke: mid-hop its base is well above the ground...
    for (size_t k = 0; k + 1 < interior.size(); ++k) {
      const double mid = 0.5 * (interior[k].t + interior[k + 1].t);
      EXPECT_GT(curve.dloa->at(mid, even(9)).root.y(), 1.0) << count << " hops, hop " << k + 1;
    }
  }
}

TEST(Bounce, FlightFollowsAParabolaThroughTheDrawnApex) {
  const Hops h = hops(3, 6.0, 3.0);
  const SpaceTimeCurve curve = build_space_time_curve(h.stroke, 0.05);
  ASSERT_GE(curve.contacts.size(), 2u);
  const Contact a = curve.contacts[1], c = curve.contacts[2];
  const double f0 = a.t + 0.5 * a.duration, f1 = c.t - 0.5 * c.duration;
  // Sampled heights of the centre of mass over the flight: one maximum, near the middle.
  std::vector<double> heights;
  for (int k = 0; k <= 20; ++k) heights.push_back(curve.dloa->at(f0 + (f1 - f0) * k / 20.0, even(9)).centre_of_mass().y());
  const auto top = std::max_element(heights.begin(), heights.end()) - heights.begin();
  EXPECT_NEAR(double(top), 10.0, 2.0);
  for (int k = 1; k <= top; ++k) EXPECT_GE(heights[k], heights[k - 1] - 1e-9);
  for (int k = int(top) + 1; k <= 20; ++k) EXPECT_LE(heights[k], heights[k - 1] + 1e-9);
  // At mid-flight the centre of mass is the drawn hop's top (9, 3): the arc is the centre's path,
  // not one raised by the body's height.
  double length = 0.0;
  for (Eigen::Index j = 1; j < h.stroke.size(); ++j) length += (h.stroke.points().row(j) - h.stroke.points().row(j - 1)).norm();
  const double body = 0.05 * length;
  const Vec2 mid = curve.dloa->at(0.5 * (f0 + f1), even(9)).centre_of_mass();
  EXPECT_LT((mid - Vec2(9.0, 3.0)).norm(), 0.05 * body) << mid.transpose();
}

// The drawn top of a hop between two contacts, as an animator would point at it: halfway along the
// stretch of samples at least 90% as far from the chord between the contacts as the farthest one.
Vec2 drawn_top(const Points2& drawn, const Eigen::VectorXd& u, const Vec2& a, const Vec2& b, double u0, double u1) {
  const Vec2 d = b - a;
  std::vector<Eigen::Index> inside;
  std::vector<double> off;
  for (Eigen::Index j = 0; j < drawn.rows(); ++j) {
    if (!(u(j) > u0 && u(j) < u1)) continue;
    const Vec2 q = drawn.row(j).transpose() - a;
    inside.push_back(j);
    off.push_back(std::abs(d.x() * q.y() - d.y() * q.x()) / d.norm());
  }
  const double farthest = *std::max_element(off.begin(), off.end());
  Eigen::Index first = -1, last = -1;
  for (size_t k = 0; k < inside.size(); ++k) {
    if (off[k] >= 0.9 * farthest) {
      if (first < 0) first = inside[k];
      last = inside[k];
    }
  }
  // Halfway along the polyline from sample `first` to sample `last`.
  double length = 0.0;
  for (Eigen::Index j = first; j < last; ++j) length += (drawn.row(j + 1) - drawn.row(j)).norm();
  double walked = 0.0;
  for (Eigen::Index j = first; j < last; ++j) {
    const double seg = (drawn.row(j + 1) - drawn.row(j)).norm();
    if (walked + seg >= 0.5 * length && seg > 0.0) {
      const double f = (0.5 * length - walked) / seg;
      return ((1.0 - f) * drawn.row(j) + f * drawn.row(j + 1)).transpose();
    }
    walked += seg;
  }
  return drawn.row(first).transpose();
}

// Issue 11: with a real two-hop pen stroke, at each hop's apex frame the line's centre of mass lies
// on the drawn arc's top (within 5% of the body's length), and no joint ever rises more than the
// body's length above the stroke's highest point.
TEST(Bounce, RecordedHopsGoWhereTheyWereDrawn) {
  for (const std::string name : {"hops2_steady", "hops2_bursty"}) {
    SCOPED_TRACE(name);
    const test::RecordedStroke s = test::load_stroke(name);
    Points2 drawn(s.position.rows(), 2);
    drawn << s.position.col(1), s.position.col(2);  // drawn in the Right view: right = +Y, up = +Z
    const TimingResult timing = clean_timing(s.position, s.delta_time);
    const Polyline2 stroke(drawn, timing.u);
    const double b = 0.08;
    const SpaceTimeCurve curve = build_space_time_curve(stroke, b);
    const double body = b * [&] {
      double l = 0.0;
      for (Eigen::Index j = 1; j < drawn.rows(); ++j) l += (drawn.row(j) - drawn.row(j - 1)).norm();
      return l;
    }();
    const double highest = drawn.col(1).maxCoeff();
    const Eigen::VectorXd params = even(9);
    for (int f = 0; f <= 400; ++f) {
      const Points2 p = curve.dloa->at(f / 400.0, params).points();
      EXPECT_LE(p.col(1).maxCoeff(), highest + body) << "t " << f / 400.0;
    }
    // Each hop: between consecutive contacts, the apex frame is mid-flight.
    ASSERT_GE(curve.contacts.size(), 3u);
    int hops_checked = 0;
    for (size_t k = 0; k + 1 < curve.contacts.size(); ++k) {
      const Contact& c0 = curve.contacts[k];
      const Contact& c1 = curve.contacts[k + 1];
      const double f0 = c0.t + 0.5 * c0.duration, f1 = c1.t - 0.5 * c1.duration;
      if (!(f1 > f0)) continue;
      const Vec2 top = drawn_top(drawn, timing.u, c0.point, c1.point, c0.u, c1.u);
      // The apex frame of a 250-frame bake: the frame nearest mid-flight.
      const double t_apex = std::round(0.5 * (f0 + f1) * 249.0) / 249.0;
      const Vec2 centre = curve.dloa->at(t_apex, params).centre_of_mass();
      EXPECT_LT((centre - top).norm(), 0.05 * body) << "hop " << k << ": " << centre.transpose() << " vs "
                                                     << top.transpose();
      ++hops_checked;
    }
    EXPECT_EQ(hops_checked, 2);
  }
}

// Issue 11 on the rig: a bake of the recorded hops drives a chain of four bones (the Blender test's
// rig, seen from the Right view), and at each hop's mid-flight the chain as the core solves it has
// its centre of mass on the drawn arc's top, to rounding: the core aims at the top of the stroke
// as drawn (its samples), not at the top of the smoothed line the body follows, whose band of
// samples near the top starts and ends elsewhere (on the bursty stroke's first hop 4.9% of the
// body beside the drawn top, 0.6% to 1.0% on the other hops). What is left of the 5% is
// Blender's evaluation between frames, measured by the Blender test.
TEST(Bounce, RecordedHopsCarryTheRigsCentreThroughTheDrawnTop) {
  const Camera camera = test::look_at(Vec3(20.0, 0.0, 0.0), Vec3::Zero(), Vec3::UnitZ(), true);
  Points3 joints(5, 3);
  joints << 0, 0, 0, 0, 0.3, 0, 0, 0.6, 0, 0, 0.9, 0, 0, 1.2, 0;
  for (const std::string name : {"hops2_steady", "hops2_bursty"}) {
    SCOPED_TRACE(name);
    const test::RecordedStroke s = test::load_stroke(name);
    const BakeInput in = test::curve_input(s.position, s.delta_time, test::make_chain(joints, {0, 0, 0, 0}),
                                           std::vector<Camera>(250, camera));
    Bake bake(in);
    const BakeResult r = bake.solve();
    const auto seen = [&](const Eigen::MatrixXd& points_as) {  // (the armature object is at the origin)
      Points2 out(points_as.rows(), 2);
      for (Eigen::Index j = 0; j < out.rows(); ++j) out.row(j) = camera.project_vp(points_as.row(j).transpose()).transpose();
      return out;
    };
    const Points2 drawn = seen(s.position);
    const double body = PolarLine::from_points(seen(joints)).total_length();
    const ChainSolver solver(in.rig.chain);
    ASSERT_GE(r.contacts.size(), 3u);
    int hops_checked = 0;
    for (size_t k = 0; k + 1 < r.contacts.size(); ++k) {
      const Contact& c0 = r.contacts[k];
      const Contact& c1 = r.contacts[k + 1];
      const double f0 = c0.t + 0.5 * c0.duration, f1 = c1.t - 0.5 * c1.duration;
      if (!(f1 > f0)) continue;
      const Vec2 top = drawn_top(drawn, r.timing.u, c0.point, c1.point, c0.u, c1.u);
      const double mid = 0.5 * (f0 + f1);
      const ChainPose pose = solver.solve(Mat4::Identity(), camera, bake.line_at(mid, r.joint_parameters));
      const Vec2 centre = PolarLine::from_points(seen(pose.joints_as)).centre_of_mass();
      EXPECT_LT((centre - top).norm(), 1e-6 * body) << "hop " << k << ": " << centre.transpose() << " vs "
                                                     << top.transpose();
      ++hops_checked;
    }
    EXPECT_EQ(hops_checked, 2);
  }
}

SpaceTimeCurveOptions forced(BehaviorChoice behavior) {
  SpaceTimeCurveOptions options;
  options.behavior = behavior;
  return options;
}

TEST(Bounce, ForcedWithoutCuspsIsAClearError) {
  const Polyline2 line(Points2{{0, 0}, {1, 0}, {2, 0}, {3, 0}}, even(4));
  EXPECT_THROW(build_space_time_curve(line, 0.2, forced(BehaviorChoice::kBounce)), std::invalid_argument);
  EXPECT_THROW(build_space_time_curve(line, 0.2, forced(BehaviorChoice::kRoll)), std::invalid_argument);
  EXPECT_NO_THROW(build_space_time_curve(line, 0.2, forced(BehaviorChoice::kPath)));
}

TEST(Roll, ALoopTurnsTheLineThroughAFullTurn) {
  for (double r : {1.0, 1.5, 2.5}) {
    const Polyline2 stroke = looped(r);
    const double b = 0.04;
    const SpaceTimeCurve curve = build_space_time_curve(stroke, b);
    const auto roll = std::find_if(curve.parts.begin(), curve.parts.end(),
                                   [](const TimedPart& p) { return p.behavior == Behavior::kRoll; });
    ASSERT_NE(roll, curve.parts.end()) << "radius " << r;
    // Turn of the line over the roll and a little around it, frame by frame, unwrapped.
    const double t0 = std::max(0.0, roll->t_begin - 0.02), t1 = std::min(1.0, roll->t_end + 0.02);
    double previous = chord_angle(curve.dloa->at(t0, even(9))), total = 0.0;
    for (int k = 1; k <= 400; ++k) {
      const double a = chord_angle(curve.dloa->at(t0 + (t1 - t0) * k / 400.0, even(9)));
      double step = a - previous;
      step -= 2.0 * kPi * std::round(step / (2.0 * kPi));
      EXPECT_LT(std::abs(step), 0.5) << "radius " << r << ": no jumps";
      total += step;
      previous = a;
    }
    EXPECT_NEAR(std::abs(total), 2.0 * kPi, 0.2 * kPi) << "radius " << r;
    // Inside the loop the line's centre stays on the stroke.
    const double mid = 0.5 * (roll->t_begin + roll->t_end);
    EXPECT_LT((curve.dloa->at(mid, even(9)).centre_of_mass() - stroke.at((1 - b) * mid + 0.5 * b)).norm(), 1e-9);
  }
}

TEST(Auto, PathHopAndLoopInOneStrokeGetAllThree) {
  // A straight run, two hops, a straight run, a loop, a straight run.
  std::vector<Vec2> pts;
  for (int j = 0; j < 60; ++j) pts.emplace_back(-12.0 + 6.0 * j / 60.0, 0.0);
  for (int j = 0; j <= 80; ++j) {
    const double x = double(j % 40) / 40.0;
    pts.emplace_back(-6.0 + 3.0 * (j / 40 + x), 2.5 * 4.0 * x * (1.0 - x));
  }
  const Polyline2 loop = looped(1.5, 300);
  for (Eigen::Index j = 0; j < loop.size(); ++j) pts.emplace_back(loop.points()(j, 0) + 10.0, loop.points()(j, 1));
  Points2 p(static_cast<Eigen::Index>(pts.size()), 2);
  for (size_t j = 0; j < pts.size(); ++j) p.row(static_cast<Eigen::Index>(j)) = pts[j].transpose();
  const Polyline2 stroke(p, even(static_cast<int>(pts.size())));
  const SpaceTimeCurve curve = build_space_time_curve(stroke, 0.03);
  bool path = false, bounce = false, roll = false;
  for (const TimedPart& part : curve.parts) {
    path = path || part.behavior == Behavior::kPath;
    bounce = bounce || part.behavior == Behavior::kBounce;
    roll = roll || part.behavior == Behavior::kRoll;
  }
  EXPECT_TRUE(path && bounce && roll);
  // The parts are consecutive in time, from 0 to 1.
  EXPECT_EQ(curve.parts.front().t_begin, 0.0);
  EXPECT_EQ(curve.parts.back().t_end, 1.0);
  for (size_t k = 1; k < curve.parts.size(); ++k) EXPECT_EQ(curve.parts[k].t_begin, curve.parts[k - 1].t_end);
  // Blended into one motion: no jumps between frames anywhere.
  Points2 previous = curve.dloa->at(0.0, even(9)).points();
  for (int f = 1; f <= 1000; ++f) {
    const Points2 now = curve.dloa->at(f / 1000.0, even(9)).points();
    EXPECT_LT((now - previous).rowwise().norm().maxCoeff(), 0.5) << "frame " << f;
    previous = now;
  }
}

TEST(Robustness, SeededRandomStrokesNeverGiveNaN) {
  std::mt19937 rng(2015);
  std::normal_distribution<double> g;
  std::uniform_int_distribution<int> sizes(2, 120);
  int errors = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int n = sizes(rng);
    Points2 p(n, 2);
    Vec2 at(0.0, 0.0), heading(1.0, 0.0);
    for (int j = 0; j < n; ++j) {
      if (trial % 3 == 0) {
        at += Vec2(g(rng), g(rng));  // random walk
      } else {
        heading = Eigen::Rotation2Dd(0.6 * g(rng)) * heading;  // smooth curve with turns
        at += (0.5 + std::abs(g(rng))) * heading;
      }
      if (trial % 7 == 0 && j % 5 == 1) at = Vec2(p.row(j - 1).transpose());  // duplicates
      p.row(j) = at.transpose();
    }
    try {
      const Polyline2 stroke(p, even(n));
      if (!(stroke.length() > 0.0)) continue;
      const SpaceTimeCurve curve = build_space_time_curve(stroke, 0.02 + 0.3 * (trial % 10) / 10.0);
      for (double t = 0.0; t <= 1.0; t += 0.05) {
        const PolarLine line = curve.dloa->at(t, even(6));
        ASSERT_TRUE(line.points().allFinite()) << "trial " << trial << " t " << t;
      }
    } catch (const std::invalid_argument&) {
      ++errors;  // a clear error is acceptable; anything else fails the test
    }
  }
  EXPECT_LT(errors, 300);
}

}  // namespace
}  // namespace sts
