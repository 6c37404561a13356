// Dynamic lines of action: the polar form, keyframed lines (local length preservation, C1 in
// time, no 2π flips, keys of any sample count and direction, holds), path-following stretch
// options, blends over an interval of influence and the trajectory correction.
#include "spacetime_sketch/dloa.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace sts {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::VectorXd even(int k) { return Eigen::VectorXd::LinSpaced(k, 0.0, 1.0); }

// A line of `segments` equal segments of `length` each, bent by `bend` radians per segment,
// starting at `root` with direction `heading`.
Points2 bent_line(int segments, double length, double heading, double bend, Vec2 root = Vec2::Zero()) {
  PolarLine p;
  p.root = root;
  p.angle = Eigen::VectorXd::LinSpaced(segments, heading, heading + bend * (segments - 1));
  p.length = Eigen::VectorXd::Constant(segments, length);
  return p.points();
}

double max_distance(const Points2& a, const Points2& b) { return (a - b).rowwise().norm().maxCoeff(); }

TEST(PolarLine, RoundTripOfRandomPolylines) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 200; ++trial) {
    Points2 p(2 + trial % 30, 2);
    for (Eigen::Index j = 0; j < p.rows(); ++j) p.row(j) << g(rng), g(rng);
    if (trial % 5 == 0) p.row(1) = p.row(0);  // a zero-length segment
    const PolarLine line = PolarLine::from_points(p);
    EXPECT_LT(max_distance(line.points(), p), 1e-12);
    for (Eigen::Index j = 1; j < line.segments(); ++j) EXPECT_LE(std::abs(line.angle(j) - line.angle(j - 1)), kPi + 1e-12);
    EXPECT_TRUE(line.angle.allFinite());
  }
}

TEST(PolarLine, AnglesMatchAtan2ForSmallAndLargeTurns) {
  // Turns between segments from tiny to nearly straight back: the series and atan2 both exact.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> turn(-3.1, 3.1), tiny(-0.3, 0.3);
  for (int trial = 0; trial < 200; ++trial) {
    PolarLine want;
    want.root = Vec2(0.1 * trial, 0.0);
    want.angle.resize(12);
    want.length = Eigen::VectorXd::Constant(12, 0.7);
    want.angle(0) = turn(rng);
    for (int j = 1; j < 12; ++j) want.angle(j) = want.angle(j - 1) + (trial % 2 ? tiny(rng) : turn(rng));
    const PolarLine got = PolarLine::from_points(want.points());
    EXPECT_LT((got.angle - want.angle).cwiseAbs().maxCoeff(), 1e-12) << trial;
  }
}

TEST(PolarLine, ASpiralOfSeveralTurnsUnwrapsSmoothly) {
  // 5 full turns in 200 segments: every step turns by the same small angle, never by ±2π.
  const Points2 spiral = bent_line(200, 0.3, 0.0, 5.0 * 2.0 * kPi / 199.0);
  const PolarLine line = PolarLine::from_points(spiral);
  for (Eigen::Index j = 1; j < line.segments(); ++j) {
    EXPECT_NEAR(line.angle(j) - line.angle(j - 1), 5.0 * 2.0 * kPi / 199.0, 1e-9) << j;
  }
  EXPECT_LT(max_distance(line.points(), spiral), 1e-9);
}

TEST(PolarLine, CentreOfMassOfAStraightLineIsItsMiddle) {
  const PolarLine line = PolarLine::from_points(bent_line(5, 2.0, 0.3, 0.0, Vec2(1, 1)));
  const Vec2 mid = Vec2(1, 1) + 5.0 * Vec2(std::cos(0.3), std::sin(0.3));
  EXPECT_LT((line.centre_of_mass() - mid).norm(), 1e-12);
}

TEST(PolarLine, FractionsFollowArcLength) {
  Points2 l(3, 2);
  l << 0, 0, 1, 0, 1, 3;  // lengths 1 and 3
  const Points2 p = points_at_fractions(l, (Eigen::VectorXd(4) << 0.0, 0.25, 0.5, 1.0).finished());
  Points2 want(4, 2);
  want << 0, 0, 1, 0, 1, 1, 1, 3;
  EXPECT_LT(max_distance(p, want), 1e-12);
}

TEST(Keyframed, KeysAreReproducedAtTheirTimes) {
  const Points2 a = bent_line(10, 0.5, 0.0, 0.1), b = bent_line(10, 0.5, 1.0, -0.2, Vec2(3, 1));
  const KeyframedDloa dloa({{0.0, a}, {1.0, b}});
  EXPECT_LT(max_distance(dloa.at(0.0, even(11)).points(), a), 1e-12);
  EXPECT_LT(max_distance(dloa.at(1.0, even(11)).points(), b), 1e-12);
}

TEST(Keyframed, LocalLengthsArePreserved) {
  // Every key has 8 segments of length 0.7 (shapes differ): every in-between keeps them.
  std::vector<KeyLine> keys;
  for (int k = 0; k < 4; ++k) keys.push_back({0.3 * k, bent_line(8, 0.7, 0.5 * k, 0.3 - 0.2 * k, Vec2(k, -k))});
  const KeyframedDloa dloa(keys);
  for (double t = 0.0; t <= 0.9; t += 0.0137) {
    const PolarLine line = dloa.at(t, even(9));
    EXPECT_LT((line.length.array() - 0.7).abs().maxCoeff(), 1e-12) << t;
  }
  // A point-based in-between would shorten the line: the polar form is what keeps length.
  const Points2 a = bent_line(8, 0.7, 0.0, 0.0), b = bent_line(8, 0.7, kPi * 0.9, 0.0);
  const Points2 linear = 0.5 * (a + b);
  EXPECT_LT(PolarLine::from_points(linear).total_length(), 0.5 * 5.6);
  EXPECT_NEAR(KeyframedDloa({{0, a}, {1, b}}).at(0.5, even(9)).total_length(), 5.6, 1e-12);
}

TEST(Keyframed, C1ContinuousInTime) {
  std::vector<KeyLine> keys;
  const double times[] = {0.0, 0.2, 0.55, 1.0};
  for (int k = 0; k < 4; ++k) keys.push_back({times[k], bent_line(6, 1.0 + 0.2 * k, 0.7 * k, 0.1 * k, Vec2(k * k, k))});
  const KeyframedDloa dloa(keys);
  const Eigen::VectorXd s = even(7);
  const double e = 1e-6;
  for (int k = 1; k < 3; ++k) {  // interior keys: left and right derivatives agree
    const double tk = times[k];
    const Points2 before = (dloa.at(tk, s).points() - dloa.at(tk - e, s).points()) / e;
    const Points2 after = (dloa.at(tk + e, s).points() - dloa.at(tk, s).points()) / e;
    EXPECT_LT(max_distance(before, after), 1e-3 * (1.0 + after.rowwise().norm().maxCoeff())) << k;
  }
}

TEST(Keyframed, NoFullTurnFlips) {
  // A line turning 170° per key for four keys: the in-betweens turn the same way all along,
  // in small steps (no 2π jump between frames).
  std::vector<KeyLine> keys;
  for (int k = 0; k < 5; ++k) keys.push_back({double(k), bent_line(4, 1.0, k * 170.0 * kPi / 180.0, 0.0)});
  const KeyframedDloa dloa(keys);
  double previous = dloa.at(0.0, even(5)).angle(0);
  for (double t = 0.01; t <= 4.0; t += 0.01) {
    const double a = dloa.at(t, even(5)).angle(0);
    EXPECT_GE(a, previous - 1e-9) << t;
    EXPECT_LT(a - previous, 0.1) << t;
    previous = a;
  }
  EXPECT_NEAR(previous, 4 * 170.0 * kPi / 180.0, 1e-9);
}

TEST(Keyframed, KeysOfOtherSampleCountsAndDirectionsAreMatched) {
  const Points2 a = bent_line(40, 0.1, 0.0, 0.02);
  const Points2 b_fine = bent_line(40, 0.1, 0.5, -0.02, Vec2(1, 0));
  // The same second key drawn with 6 points and from its other end.
  const Points2 b_coarse = points_at_fractions(b_fine, even(6)).colwise().reverse();
  const KeyframedDloa fine({{0, a}, {1, b_fine}}), coarse({{0, a}, {1, b_coarse}});
  const Eigen::VectorXd s = even(6);
  for (double t : {0.0, 0.3, 0.7, 1.0}) {
    // Same geometry up to the chords of the coarse key's 5 segments.
    EXPECT_LT(max_distance(fine.at(t, s).points(), coarse.at(t, s).points()), 0.05) << t;
  }
  EXPECT_LT((coarse.at(1.0, s).root - b_fine.row(0).transpose()).norm(), 1e-12);  // reversed back
}

TEST(Keyframed, HoldsStayStill) {
  const Points2 a = bent_line(5, 1.0, 0.0, 0.2), b = bent_line(5, 1.0, 1.2, -0.3, Vec2(2, 2));
  const KeyframedDloa dloa({{0.0, a}, {1.0, b}, {2.0, b}, {3.0, a}});
  const Points2 held = dloa.at(1.0, even(6)).points();
  for (double t = 1.0; t <= 2.0; t += 0.05) EXPECT_LT(max_distance(dloa.at(t, even(6)).points(), held), 1e-12) << t;
  // No overshoot into the hold: between the first two keys the root stays between theirs.
  for (double t = 0.0; t <= 1.0; t += 0.05) {
    const Vec2 r = dloa.at(t, even(6)).root;
    EXPECT_GE(r.x(), -1e-12);
    EXPECT_LE(r.x(), 2.0 + 1e-12);
  }
}

TEST(Keyframed, BadKeysThrow) {
  EXPECT_THROW(KeyframedDloa({}), std::invalid_argument);
  EXPECT_THROW(KeyframedDloa({{0.0, bent_line(2, 1, 0, 0)}, {0.0, bent_line(2, 1, 0, 0)}}), std::invalid_argument);
  EXPECT_THROW(KeyframedDloa({{0.0, Points2(1, 2)}}), std::invalid_argument);
}

Polyline2 straight_stroke(int n, double length) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) p.row(j) << length * j / (n - 1), 0.0;
  return Polyline2(p, Eigen::VectorXd::LinSpaced(n, 0.0, 1.0));
}

// A stroke drawn fast (long segments) in its first half and slow in its second.
Polyline2 uneven_stroke() {
  Points2 p(21, 2);
  double x = 0.0;
  for (int j = 0; j < 21; ++j) {
    p.row(j) << x, 0.0;
    x += j < 10 ? 2.0 : 0.5;
  }
  return Polyline2(p, Eigen::VectorXd::LinSpaced(21, 0.0, 1.0));
}

TEST(PathFollowingDloa, StretchFollowsPenSpeedAndOptionsShapeIt) {
  const Eigen::VectorXd s = even(5);
  const double b = 0.2;
  const PathFollowingDloa plain(uneven_stroke(), b), rigid(uneven_stroke(), b, {0.0}),
      exaggerated(uneven_stroke(), b, {2.0}), clamped(uneven_stroke(), b, {1.0, 1.5});
  const double rest = b * uneven_stroke().length();
  const double fast = plain.at(0.0, s).total_length(), slow = plain.at(1.0, s).total_length();
  EXPECT_GT(fast, rest);
  EXPECT_LT(slow, rest);  // squash where the pen was slow
  EXPECT_NEAR(rigid.at(0.0, s).total_length(), rest, 1e-9);
  EXPECT_NEAR(rigid.at(1.0, s).total_length(), rest, 1e-9);
  EXPECT_NEAR(exaggerated.at(0.0, s).total_length(), rest * std::pow(fast / rest, 2.0), 1e-9);
  EXPECT_LE(clamped.at(0.0, s).total_length(), 1.5 * rest + 1e-9);
  EXPECT_GE(clamped.at(1.0, s).total_length(), rest / 1.5 - 1e-9);
  EXPECT_THROW(PathFollowingDloa(uneven_stroke(), 1.2), std::invalid_argument);
  EXPECT_THROW(PathFollowingDloa(uneven_stroke(), 0.2, {-1.0}), std::invalid_argument);
}

TEST(PathFollowingDloa, WindowEndsAtTheStrokesEnds) {
  const PathFollowingDloa dloa(straight_stroke(11, 10.0), 0.25);
  EXPECT_LT((dloa.at(0.0, even(3)).root - Vec2(0, 0)).norm(), 1e-12);
  EXPECT_LT((Vec2(dloa.at(1.0, even(3)).points().row(2).transpose()) - Vec2(10, 0)).norm(), 1e-12);
}

// A line continuing another behind it (issue 13, point 4): the tail behind the spine.
TEST(TrailingDloa, ContinuesTheLineAheadAndPassesTheSamePointsLater) {
  const double b = 0.2, tail = 0.15;
  const PathFollowingDloa ahead(uneven_stroke(), b);
  const TrailingDloa behind(uneven_stroke(), b, tail);
  const Eigen::VectorXd s = even(6);
  for (double t = 0.0; t <= 1.0; t += 0.05) {
    // Its s = 1 end is where the line ahead starts.
    const PolarLine a = ahead.at(t, s), line = behind.at(t, s);
    EXPECT_LT((Vec2(line.points().row(5).transpose()) - a.root).norm(), 1e-12) << t;
    // Where its window is on the stroke, each point is the stroke's point there: the point the
    // line ahead passed earlier.
    for (Eigen::Index k = 0; k < s.size(); ++k) {
      const double w = TrailingDloa::window(s(k), t, b, tail);
      if (w < 0.0) continue;
      EXPECT_LT((Vec2(line.points().row(k).transpose()) - uneven_stroke().at(w)).norm(), 1e-12) << t << " " << k;
      const double earlier = (w - b * s(k)) / (1.0 - b);  // the time the line ahead's point s(k) was there
      ASSERT_LE(earlier, t);
      EXPECT_LT((Vec2(ahead.at(earlier, s).points().row(k).transpose()) - uneven_stroke().at(w)).norm(), 1e-9);
    }
  }
}

TEST(TrailingDloa, BeforeTheStrokeItLiesOnTheStraightExtensionAtRestLengths) {
  // A straight stroke along x from 0 to 10, drawn at an even speed: the extension is the -x axis.
  const double b = 0.25, tail = 0.3;
  const TrailingDloa behind(straight_stroke(11, 10.0), b, tail, {0.0});
  const PolarLine line = behind.at(0.0, even(4));  // window [-0.3, 0]: wholly before the start
  for (Eigen::Index k = 0; k < 4; ++k) {
    const double w = TrailingDloa::window(even(4)(k), 0.0, b, tail);
    EXPECT_LT((Vec2(line.points().row(k).transpose()) - Vec2(10.0 * w, 0.0)).norm(), 1e-12) << k;
  }
  EXPECT_NEAR(line.total_length(), tail * 10.0, 1e-12);  // its rest length
  // Partly on the stroke (as drawn: no stretch option): straight through the start, even lengths.
  const PolarLine later = TrailingDloa(straight_stroke(11, 10.0), b, tail).at(0.2, even(7));
  EXPECT_LT(later.angle.cwiseAbs().maxCoeff(), 1e-12);
  for (Eigen::Index j = 0; j < later.segments(); ++j) EXPECT_NEAR(later.length(j), tail * 10.0 / 6.0, 1e-12) << j;
  EXPECT_THROW(TrailingDloa(straight_stroke(11, 10.0), 1.0, 0.2), std::invalid_argument);
  EXPECT_THROW(TrailingDloa(straight_stroke(11, 10.0), 0.2, 0.0), std::invalid_argument);
  EXPECT_THROW(TrailingDloa(straight_stroke(11, 10.0), 0.2, 0.1, {-1.0}), std::invalid_argument);
}

// Key lines drawn relative to what the line hangs from, carried by it (a flap on a flying body).
TEST(CarriedDloa, TurnsAndMovesTheLineWithItsFrame) {
  Points2 key(2, 2);
  key << 0.0, 0.0, 1.0, 0.0;
  const auto relative = std::make_shared<const KeyframedDloa>(std::vector<KeyLine>{{0.0, key}});
  Points2 root(3, 2);
  root << 0.0, 0.0, 1.0, 0.0, 2.0, 0.0;
  Eigen::VectorXd phi(3);
  phi << 0.0, kPi / 4.0, kPi / 2.0;
  const CarriedDloa carried(relative, root, phi);
  const Points2 end = carried.at(1.0, even(2)).points();
  EXPECT_LT((Vec2(end.row(0).transpose()) - Vec2(2.0, 0.0)).norm(), 1e-12);
  EXPECT_LT((Vec2(end.row(1).transpose()) - Vec2(2.0, 1.0)).norm(), 1e-12);
  const Points2 middle = carried.at(0.5, even(2)).points();  // (a sample: frame 1 of 3)
  EXPECT_LT((Vec2(middle.row(1).transpose()) - Vec2(1.0 + std::sqrt(0.5), std::sqrt(0.5))).norm(), 1e-12);
  const auto [r, turn] = carried.frame_at(0.25);  // between samples: linear
  EXPECT_LT((r - Vec2(0.5, 0.0)).norm(), 1e-12);
  EXPECT_NEAR(turn, kPi / 8.0, 1e-12);
  EXPECT_NEAR(carried.at(0.3, even(3)).total_length(), 1.0, 1e-12);  // lengths kept
  EXPECT_THROW(CarriedDloa(relative, Points2(2, 2), Eigen::VectorXd(3)), std::invalid_argument);
}

TEST(Influence, WeightsAreSmoothAndBounded) {
  const Influence in{0.2, 0.5, 0.9};
  EXPECT_EQ(in.weight(0.1), 0.0);
  EXPECT_EQ(in.weight(0.5), 1.0);
  EXPECT_EQ(in.weight(0.95), 0.0);
  const double e = 1e-7;
  for (double t : {0.2, 0.5, 0.9}) EXPECT_NEAR((in.weight(t + e) - in.weight(t)) / e, (in.weight(t) - in.weight(t - e)) / e, 1e-4);
  const Influence hold{-std::numeric_limits<double>::infinity(), 0.3, std::numeric_limits<double>::infinity()};
  EXPECT_EQ(hold.weight(-5.0), 1.0);
  EXPECT_EQ(hold.weight(5.0), 1.0);
}

struct Fixed : Dloa {
  explicit Fixed(Points2 p) : points(std::move(p)) {}
  PolarLine at(double, const Eigen::VectorXd& s) const override {
    return PolarLine::from_points(points_at_fractions(points, s));
  }
  Points2 points;
};

TEST(Blend, ReproducesEitherSideAndTakesTheShortWayRound) {
  const auto base = std::make_shared<Fixed>(bent_line(4, 1.0, 0.0, 0.0));
  // The overlay points the same way as the base: blended, the line must not spin.
  auto overlay_line = PolarLine::from_points(bent_line(4, 1.0, 0.0, 0.0, Vec2(0, 2)));
  overlay_line.angle.array() += 2 * kPi;
  const auto overlay = std::make_shared<Fixed>(overlay_line.points());
  const BlendDloa blended(base, overlay, {0.0, 0.5, 1.0});
  const Eigen::VectorXd s = even(5);
  EXPECT_LT(max_distance(blended.at(0.0, s).points(), base->points), 1e-12);
  EXPECT_LT(max_distance(blended.at(0.5, s).points(), overlay->points), 1e-12);
  for (double t = 0.0; t <= 1.0; t += 0.05) {
    const PolarLine line = blended.at(t, s);
    EXPECT_LT(std::abs(line.angle(0) - std::round(line.angle(0) / (2 * kPi)) * 2 * kPi), 1e-9) << t;
    EXPECT_NEAR(line.root.y(), 2.0 * (Influence{0.0, 0.5, 1.0}.weight(t)), 1e-12);
  }
}

TEST(Blend, KeptDirectionsMatchTheBlendedAngles) {
  // Blended lines keep their segments' directions (a cache); they must be the blended angles'.
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 100; ++trial) {
    Points2 pa(9, 2), pb(9, 2);
    for (int j = 0; j < 9; ++j) {
      pa.row(j) << j + 0.3 * g(rng), 0.3 * g(rng);
      pb.row(j) << 0.5 * g(rng), j + 2.0 * g(rng);  // turns far from a's: both series and sin/cos
    }
    const PolarLine a = PolarLine::from_points(pa), b = PolarLine::from_points(pb);
    for (double w : {0.01, 0.3, 0.5, 0.97}) {
      const PolarLine m = blend(a, b, w);
      ASSERT_EQ(m.direction.rows(), m.segments());
      for (Eigen::Index j = 0; j < m.segments(); ++j) {
        EXPECT_NEAR(m.direction(j, 0), std::cos(m.angle(j)), 1e-14);
        EXPECT_NEAR(m.direction(j, 1), std::sin(m.angle(j)), 1e-14);
      }
    }
  }
}

TEST(TrajectoryCorrection, CentreOfMassFollowsTheTrajectory) {
  const auto base = std::make_shared<PathFollowingDloa>(uneven_stroke(), 0.2);
  const auto arc = [](double t) { return Vec2(10.0 * t, 3.0 * std::sin(kPi * t)); };
  const TrajectoryCorrection corrected(base, arc);
  for (double t = 0.0; t <= 1.0; t += 0.1) {
    const PolarLine line = corrected.at(t, even(9)), raw = base->at(t, even(9));
    EXPECT_LT((line.centre_of_mass() - arc(t)).norm(), 1e-12) << t;
    EXPECT_LT((line.angle - raw.angle).cwiseAbs().maxCoeff(), 1e-15);  // shape unchanged
  }
}

}  // namespace
}  // namespace sts
