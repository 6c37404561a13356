// Stroke timing (timing.hpp): clean_timing turns the pen's delta_time into the stroke parameter u.
// Covers the index fallback, the invariants of u, steady timing (u proportional to arc length),
// per-point increments, bursts (synthetic and recorded in Blender), a long first gap, the speed
// jitter filter (jitter within a few samples removed; pauses, the time of each run between pauses
// and speed changes that last longer kept), and errors.
#include "spacetime_sketch/timing.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sts {
namespace {

using test::cumulative_arc;
using test::load_stroke;
using test::near_vec;

Eigen::MatrixXd straight_line(int n) {
  Eigen::MatrixXd p(n, 2);
  for (int j = 0; j < n; ++j) p.row(j) << j, 0.0;
  return p;
}

// Points on a straight 3D line at the given distances from its start.
Eigen::MatrixXd line_at(const Eigen::VectorXd& distance) {
  const Eigen::Vector3d origin(0.5, -1.0, 2.0), dir = Eigen::Vector3d(1.0, 2.0, -0.5).normalized();
  Eigen::MatrixXd p(distance.size(), 3);
  for (Eigen::Index j = 0; j < distance.size(); ++j) p.row(j) = (origin + distance(j) * dir).transpose();
  return p;
}

// Unevenly spaced distances: 0, then gaps cycling through 1, 0.3, 2.2, 0.7, ...
Eigen::VectorXd uneven_distances(int n) {
  const double gaps[] = {1.0, 0.3, 2.2, 0.7, 1.6};
  Eigen::VectorXd d(n);
  d(0) = 0.0;
  for (int j = 1; j < n; ++j) d(j) = d(j - 1) + gaps[(j - 1) % 5];
  return d;
}

// Checks what every parameter must satisfy: #N finite values from exactly 0 to exactly 1, non-decreasing.
void expect_valid_parameter(const TimingResult& r, Eigen::Index n) {
  ASSERT_EQ(r.u.size(), n);
  EXPECT_TRUE(r.u.allFinite());
  EXPECT_EQ(r.u(0), 0.0);
  EXPECT_EQ(r.u(n - 1), 1.0);
  for (Eigen::Index j = 1; j < n; ++j) EXPECT_GE(r.u(j), r.u(j - 1)) << "at sample " << j;
  EXPECT_FALSE(r.note.empty());
}

// Speed along the stroke per unit of u over each interval [j-1, j] (index j - 1 of the result).
Eigen::VectorXd speeds(const Eigen::MatrixXd& points, const Eigen::VectorXd& u) {
  const Eigen::VectorXd arc = cumulative_arc(points);
  Eigen::VectorXd v(u.size() - 1);
  for (Eigen::Index j = 1; j < u.size(); ++j) {
    const double da = arc(j) - arc(j - 1), du = u(j) - u(j - 1);
    v(j - 1) = du > 0.0 ? da / du : std::numeric_limits<double>::infinity();
  }
  return v;
}

// Largest ratio of speeds between neighbouring intervals that both have length (infinite when
// an interval of positive length has no u). *where: the sample between the two intervals.
double max_neighbour_speed_ratio(const Eigen::MatrixXd& points, const Eigen::VectorXd& u,
                                 Eigen::Index* where = nullptr) {
  const Eigen::VectorXd arc = cumulative_arc(points);
  const Eigen::VectorXd v = speeds(points, u);
  double worst = 1.0;
  for (Eigen::Index k = 1; k < v.size(); ++k) {
    if (!(arc(k) - arc(k - 1) > 0.0) || !(arc(k + 1) - arc(k) > 0.0)) continue;
    const double ratio = (!std::isfinite(v(k)) || !std::isfinite(v(k - 1)))
                             ? std::numeric_limits<double>::infinity()
                             : std::max(v(k) / v(k - 1), v(k - 1) / v(k));
    if (ratio > worst) {
      worst = ratio;
      if (where) *where = k;
    }
  }
  return worst;
}

// ----- Index fallback --------------------------------------------------------------------------

TEST(Timing, NoDurationWithoutPenTiming) {
  const Eigen::MatrixXd p = line_at(Eigen::VectorXd::LinSpaced(5, 0.0, 4.0));
  EXPECT_EQ(clean_timing(p, Eigen::VectorXd()).duration, 0.0);
  EXPECT_EQ(arc_length_parameter(p).duration, 0.0);
}

TEST(Timing, NoPenTimingFallsBackToIndex) {
  const TimingResult r = clean_timing(straight_line(5), Eigen::VectorXd());
  EXPECT_EQ(r.source, TimingSource::kIndex);
  EXPECT_TRUE(r.u.isApprox(Eigen::VectorXd::LinSpaced(5, 0.0, 1.0)));
}

TEST(Timing, IndexFallbackIgnoresSpacing) {
  // Uneven spacing: the index parameter is j / (N - 1), not the arc length.
  const Eigen::MatrixXd p = line_at(uneven_distances(7));
  const TimingResult r = clean_timing(p, Eigen::VectorXd());
  EXPECT_EQ(r.source, TimingSource::kIndex);
  expect_valid_parameter(r, 7);
  EXPECT_TRUE(near_vec(r.u, Eigen::VectorXd::LinSpaced(7, 0.0, 1.0), 1e-15));
  EXPECT_EQ(r.samples_retimed, 0);
}

TEST(Timing, AllZeroOrConstantDeltaTimeFallsBackToIndex) {
  const Eigen::MatrixXd p = line_at(uneven_distances(6));
  for (const double value : {0.0, 0.75}) {
    const TimingResult r = clean_timing(p, Eigen::VectorXd::Constant(6, value));
    EXPECT_EQ(r.source, TimingSource::kIndex) << "constant delta_time " << value;
    expect_valid_parameter(r, 6);
    EXPECT_TRUE(near_vec(r.u, Eigen::VectorXd::LinSpaced(6, 0.0, 1.0), 1e-15));
  }
}

TEST(Timing, NonFiniteDeltaTimeFallsBackToIndex) {
  const Eigen::MatrixXd p = line_at(uneven_distances(6));
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  for (const double b : bad) {
    for (const Eigen::Index where : {Eigen::Index(0), Eigen::Index(3), Eigen::Index(5)}) {
      Eigen::VectorXd dt = Eigen::VectorXd::LinSpaced(6, 0.0, 0.5);
      dt(where) = b;
      const TimingResult r = clean_timing(p, dt);
      EXPECT_EQ(r.source, TimingSource::kIndex) << b << " at " << where;
      expect_valid_parameter(r, 6);
      EXPECT_TRUE(near_vec(r.u, Eigen::VectorXd::LinSpaced(6, 0.0, 1.0), 1e-15));
    }
  }
}

TEST(Timing, IndexParameter) {
  EXPECT_TRUE(near_vec(index_parameter(2), Eigen::Vector2d(0.0, 1.0), 0.0));
  const Eigen::VectorXd u = index_parameter(5);
  EXPECT_TRUE(near_vec(u, Eigen::VectorXd::LinSpaced(5, 0.0, 1.0), 1e-15));
  EXPECT_THROW(index_parameter(1), std::invalid_argument);
  EXPECT_THROW(index_parameter(0), std::invalid_argument);
}

TEST(Timing, SourceNames) {
  EXPECT_STREQ(to_string(TimingSource::kPen), "pen");
  EXPECT_STREQ(to_string(TimingSource::kIndex), "index");
}

// ----- Invariants ------------------------------------------------------------------------------

TEST(Timing, RecordedStrokesGiveValidPenParameters) {
  for (const std::string& name : test::recorded_stroke_names()) {
    SCOPED_TRACE(name);
    const test::RecordedStroke s = load_stroke(name);
    ASSERT_GE(s.position.rows(), 20);
    EXPECT_TRUE((s.position.col(0).array() == 0.0).all()) << "recorded in the plane x = 0";
    const TimingResult r = clean_timing(s.position, s.delta_time);
    EXPECT_EQ(r.source, test::recorded_timing_source(name)) << r.note;
    EXPECT_GT(r.duration, 0.0);
    expect_valid_parameter(r, s.position.rows());
    // Only distances matter: the 2D (y, z) stroke gives the same parameter.
    const TimingResult r2 = clean_timing(s.position.rightCols(2), s.delta_time);
    EXPECT_TRUE(near_vec(r2.u, r.u, 1e-12));
  }
}

TEST(Timing, RandomInputsGiveValidParameters) {
  std::mt19937 rng(20150801);
  std::uniform_real_distribution<double> coord(-3.0, 3.0), step(0.0, 0.05), coin(0.0, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + trial % 40;
    Eigen::MatrixXd p(n, 2);
    for (int j = 0; j < n; ++j) p.row(j) << coord(rng), coord(rng);
    if (trial % 7 == 0 && n > 2) p.row(1) = p.row(0);  // a repeated point
    Eigen::VectorXd dt(n);
    const int kind = trial % 4;
    double t = 0.0;
    for (int j = 0; j < n; ++j) {
      if (kind == 0) {  // monotone times with bursts (repeats) and a long first gap
        if (j > 0 && coin(rng) > 0.5) t += (j == 1 ? 0.8 : step(rng));
        dt(j) = t;
      } else if (kind == 1) {  // non-negative increments
        dt(j) = j == 0 ? 0.0 : step(rng);
      } else if (kind == 2) {  // jittery times with a negative value: raised
        t += step(rng) - 0.015;
        dt(j) = t;
      } else {  // random non-negative values, no order
        dt(j) = step(rng) * 10.0;
      }
    }
    SCOPED_TRACE(::testing::Message() << "trial " << trial << " kind " << kind);
    const TimingResult r = clean_timing(p, dt);
    expect_valid_parameter(r, n);
  }
}

// ----- Pen timing ------------------------------------------------------------------------------

TEST(Timing, SteadyPenOnStraightLineGivesArcLengthParameter) {
  // Constant speed over uneven spacing: time is proportional to distance, and so must be u (the
  // jitter filter keeps a constant speed, also on 4 samples, shorter than its Gaussian's reach).
  for (const int n : {12, 4}) {
    SCOPED_TRACE(::testing::Message() << n << " samples");
    const Eigen::VectorXd d = uneven_distances(n);
    const Eigen::MatrixXd p = line_at(d);
    const double speed = 37.0;  // units per second
    const TimingResult r = clean_timing(p, d / speed);
    EXPECT_EQ(r.source, TimingSource::kPen);
    expect_valid_parameter(r, n);
    EXPECT_TRUE(near_vec(r.u, d / d(n - 1), 1e-12));
    EXPECT_NEAR(r.duration, d(n - 1) / speed, 1e-12);  // how long the drawing took
    // The index parameter would differ clearly on this spacing.
    EXPECT_GT((Eigen::VectorXd::LinSpaced(n, 0.0, 1.0) - d / d(n - 1)).cwiseAbs().maxCoeff(), 0.05);
  }
}

// The jitter filter's reach: its Gaussian's deviation is 3 median segment lengths, cut at 3 deviations.
constexpr double kReachSegments = 9.0;

TEST(Timing, PenTimingSpeedChangesAreKept) {
  // 40 equal segments slow, 40 twice as fast: a change that lasts longer than the filter's reach.
  // u stays the drawn time wherever the reach sees one speed only (the ends of the stroke, the
  // time of each half), and across the change the speed goes from slow to fast without overshoot.
  const int n = 81, change = 40;
  Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.0, 80.0), t(n);
  for (int j = 0; j < n; ++j) t(j) = j <= change ? 0.02 * j : 0.02 * change + 0.01 * (j - change);
  const Eigen::MatrixXd p = line_at(d);
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  const Eigen::VectorXd drawn = t / t(n - 1), v = speeds(p, r.u);
  const double slow = t(n - 1) / 0.02, fast = t(n - 1) / 0.01;  // length per unit of u
  for (int j = 0; j < n; ++j) {
    if (std::abs(j - change) > kReachSegments + 1) {
      EXPECT_NEAR(r.u(j), drawn(j), 1e-12) << "sample " << j;
    }
  }
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    EXPECT_GE(v(k), slow * (1.0 - 1e-9)) << k;
    EXPECT_LE(v(k), fast * (1.0 + 1e-9)) << k;
    if (k > 0) {
      EXPECT_GE(v(k), v(k - 1) * (1.0 - 1e-9)) << k;
    }
  }
  // The filter works here: the change is spread over a few segments on either side (and the
  // sample at the change moves by about 1% of the stroke's time).
  EXPECT_GT((r.u - drawn).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Timing, PenTimingSpeedChangesAreKeptThroughJitter) {
  // The same slow and fast halves, the time of every other segment 30% longer and of the others
  // 30% shorter (raw speeds jump 1.86x at every sample): away from the change and the ends the
  // speed is its half's, within 1%, the two halves twice as fast as each other.
  const int n = 81, change = 40;
  Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.0, 80.0), t(n);
  t(0) = 0.0;
  for (int j = 1; j < n; ++j) t(j) = t(j - 1) + (j <= change ? 0.02 : 0.01) * (j % 2 ? 1.3 : 0.7);
  const Eigen::MatrixXd p = line_at(d);
  ASSERT_GT(max_neighbour_speed_ratio(p, t / t(n - 1)), 1.8);
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  const Eigen::VectorXd v = speeds(p, r.u);
  const double slow = t(n - 1) / 0.02, fast = t(n - 1) / 0.01;  // length per unit of u, on average
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    const double from_change = std::abs(double(k) + 0.5 - change), from_ends = std::min(double(k), double(n - 2 - k));
    if (from_change < kReachSegments + 1 || from_ends < kReachSegments) continue;
    EXPECT_NEAR(v(k) / (k < change ? slow : fast), 1.0, 0.01) << "segment " << k;
  }
  // Beyond the reach of the change, u is the drawn time to within the jitter (6 ms of 1.2 s).
  for (int j = 0; j < n; ++j) {
    if (std::abs(j - change) > kReachSegments + 1) {
      EXPECT_NEAR(r.u(j), t(j) / t(n - 1), 0.006 / 1.2) << "sample " << j;
    }
  }
}

TEST(Timing, AlternatingSpeedsComeOutUniform) {
  // Equal segments taking alternately 10 and 30 ms (the speed 3x and 1x), the first 18 ms (near
  // the mean, so that step 4 leaves it): the speed comes out uniform within 1% beyond the filter's
  // reach from the ends, and within 8% at the ends, where whether the jitter started fast or slow
  // is not known (the end times stay).
  for (const int n : {12, 30, 101}) {
    SCOPED_TRACE(::testing::Message() << n << " samples");
    const Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.0, 0.4 * (n - 1));
    Eigen::VectorXd t(n);
    t(0) = 0.0;
    for (int j = 1; j < n; ++j) t(j) = t(j - 1) + (j == 1 ? 0.018 : 0.01 * (j % 2 ? 1.0 : 3.0));
    const Eigen::MatrixXd p = line_at(d);
    ASSERT_NEAR(max_neighbour_speed_ratio(p, t / t(n - 1)), 3.0, 1e-9);
    const TimingResult r = clean_timing(p, t);
    EXPECT_EQ(r.source, TimingSource::kPen);
    expect_valid_parameter(r, n);
    EXPECT_NE(r.note.find("speed jitter smoothed"), std::string::npos) << r.note;
    EXPECT_EQ(r.note.find("first gap"), std::string::npos) << r.note;
    const Eigen::VectorXd v = speeds(p, r.u) / d(n - 1);  // the mean speed is 1
    EXPECT_LT(max_neighbour_speed_ratio(p, r.u), 1.03);
    for (Eigen::Index k = 0; k < v.size(); ++k) {
      const bool inner = std::min(double(k), double(v.size() - 1 - k)) >= kReachSegments;
      EXPECT_NEAR(v(k), 1.0, inner ? 0.01 : 0.08) << "segment " << k;
    }
  }
}

TEST(Timing, UnevenSpacingAtEvenTimesComesOutSteady) {
  // As Blender records a steady pen: an event every 46 ms, the distance between events jumping
  // (0.15 to 0.75, the speed 5x from one sample to the next); on a curve. The speed comes out
  // within 1.1x from each sample to the next (raw: up to 5x) and within 15% of the mean (away from
  // the ends).
  const int n = 80;
  const double gaps[] = {0.3, 0.75, 0.15, 0.5, 0.2, 0.6, 0.35};
  Eigen::MatrixXd p(n, 2);
  Eigen::VectorXd t(n);
  double along = 0.0;
  for (int j = 0; j < n; ++j) {
    if (j > 0) along += gaps[j % 7];
    p.row(j) << 4.0 * std::cos(along / 4.0), 4.0 * std::sin(along / 4.0);  // on a circle of radius 4
    t(j) = 0.046 * j;
  }
  ASSERT_GT(max_neighbour_speed_ratio(p, t / t(n - 1)), 4.0);
  const TimingResult r = clean_timing(p, t);
  expect_valid_parameter(r, n);
  EXPECT_LT(max_neighbour_speed_ratio(p, r.u), 1.1);
  const Eigen::VectorXd v = speeds(p, r.u) / cumulative_arc(p)(n - 1);
  for (Eigen::Index k = 10; k + 10 < v.size(); ++k) EXPECT_NEAR(v(k), 1.0, 0.15) << "segment " << k;
}

// Per-point increments over 41 equal segments: 10 ms on the first half, 30 ms on the second, each
// alternately 20% longer (so they go down at every other step); first: the first value.
Eigen::VectorXd slow_second_half_increments(double first) {
  Eigen::VectorXd inc(41);
  inc(0) = first;
  for (int j = 1; j < 41; ++j) inc(j) = (j <= 20 ? 0.01 : 0.03) * (j % 2 ? 1.0 : 1.2);
  return inc;
}

TEST(Timing, PerPointIncrementsAreSummed) {
  // Per-point increments (non-monotone, all >= 0) over equal segments, the pen three times slower
  // over the second half: u must be the summed times (neither the index nor the arc length, which
  // agree here), to within what the jitter filter moves (the 20% jitter, the change's rounding).
  const Eigen::VectorXd inc = slow_second_half_increments(0.0);
  Eigen::VectorXd summed(inc.size());
  summed(0) = 0.0;
  for (Eigen::Index j = 1; j < inc.size(); ++j) summed(j) = summed(j - 1) + inc(j);
  const Eigen::MatrixXd p = line_at(Eigen::VectorXd::LinSpaced(inc.size(), 0.0, 4.0));
  const TimingResult r = clean_timing(p, inc);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, inc.size());
  EXPECT_TRUE(near_vec(r.u, summed / summed(summed.size() - 1), 0.04));
  // The fixture tells the readings apart: the index (= arc length here), or the values read as
  // times raised where they go down, would give a clearly different parameter.
  EXPECT_GT((r.u - Eigen::VectorXd::LinSpaced(inc.size(), 0.0, 1.0)).cwiseAbs().maxCoeff(), 0.2);
  Eigen::VectorXd raised = inc;
  for (Eigen::Index j = 1; j < raised.size(); ++j) raised(j) = std::max(raised(j), raised(j - 1));
  EXPECT_GT((r.u - raised / raised.maxCoeff()).cwiseAbs().maxCoeff(), 0.3);
}

TEST(Timing, PerPointIncrementsWithNonZeroFirstValue) {
  // The first value is the first point's offset from the stroke's start: it does not move u.
  const Eigen::MatrixXd p = line_at(Eigen::VectorXd::LinSpaced(41, 0.0, 4.0));
  const TimingResult r = clean_timing(p, slow_second_half_increments(0.3));
  EXPECT_EQ(r.source, TimingSource::kPen);
  EXPECT_TRUE(near_vec(r.u, clean_timing(p, slow_second_half_increments(0.0)).u, 1e-12));
  EXPECT_GT((r.u - Eigen::VectorXd::LinSpaced(41, 0.0, 1.0)).cwiseAbs().maxCoeff(), 0.2);
}

// Distances of a stroke drawn at constant speed in groups: group k covers [k, k + 1] with its
// samples at the uneven fractions 0.15, 0.5, 1 (more samples: spread evenly after 0.5).
Eigen::VectorXd grouped_distances(int groups, int per) {
  Eigen::VectorXd d(1 + groups * per);
  d(0) = 0.0;
  for (int k = 0; k < groups; ++k) {
    for (int i = 0; i < per; ++i) {
      const double f = i == 0 ? 0.15 : (i == per - 1 ? 1.0 : 0.5 + 0.5 * (i - 1) / double(per - 1));
      d(1 + k * per + i) = k + f;
    }
  }
  return d;
}

TEST(Timing, SyntheticBurstsAreSpreadByArcLength) {
  // Points arriving three at a time every 0.1 s, each group covering the same length unevenly:
  // a constant speed, so the cleaned u must be proportional to arc length (not to the index).
  // (The bursts hold all of the time: timed by arc length, step 7, with a notice.)
  const int groups = 8, per = 3, n = 1 + per * groups;
  Eigen::VectorXd t(n);
  t(0) = 0.0;
  for (int j = 1; j < n; ++j) t(j) = 0.1 * ((j - 1) / per + 1);
  const Eigen::VectorXd d = grouped_distances(groups, per);
  const TimingResult r = clean_timing(line_at(d), t);
  EXPECT_EQ(r.source, TimingSource::kArcLength);
  EXPECT_NE(r.notice.find("bursts"), std::string::npos) << r.notice;
  EXPECT_NEAR(r.duration, 0.8, 1e-12);
  expect_valid_parameter(r, n);
  for (int j = 1; j < n; ++j) EXPECT_GT(r.u(j), r.u(j - 1)) << "at sample " << j;
  EXPECT_TRUE(near_vec(r.u, d / d(n - 1), 1e-12));
  EXPECT_GT(r.samples_retimed, 0);
}

TEST(Timing, BurstsWithJitteredTimesAreSpreadByArcLength) {
  // The same, six per group every 0.15 s, but the times inside a group differ by 0.2 ms (as Blender
  // records them): most positive steps are these ticks, yet each group is still one burst, so u
  // stays proportional to arc length and its speed even.
  const int groups = 8, per = 6, n = 1 + per * groups;
  Eigen::VectorXd t(n);
  t(0) = 0.0;
  for (int j = 1; j < n; ++j) t(j) = 0.15 * ((j - 1) / per + 1) + 0.0002 * ((j - 1) % per);
  const Eigen::VectorXd d = grouped_distances(groups, per);
  const Eigen::MatrixXd p = line_at(d);
  ASSERT_GT(max_neighbour_speed_ratio(p, t / t(n - 1)), 100.0);  // raw: bursts
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kArcLength);  // (the bursts hold all of the time)
  expect_valid_parameter(r, n);
  EXPECT_LT(max_neighbour_speed_ratio(p, r.u), 1.05);
  EXPECT_TRUE(near_vec(r.u, d / d(n - 1), 0.01));
}

TEST(Timing, WithinABurstTimeFollowsArcLength) {
  // A steady pen (0.01 s over each unit segment) with three bursts in it: six samples, unevenly
  // spaced over 3 units, delivered at once (0.2 ms ticks, the last 0.03 s after the burst's start,
  // the time they took to draw). The
  // bursts hold 0.09 s of the drawing's 0.6: the pen timing is kept (no notice), and inside each
  // burst the time follows arc length: u is proportional to arc length everywhere.
  std::vector<double> d{0.0}, t{0.0};
  const double spots[] = {0.1, 0.6, 0.8, 1.9, 2.3, 3.0};
  for (int k = 0; k < 3; ++k) {
    for (int j = 0; j < 17; ++j) d.push_back(d.back() + 1.0), t.push_back(t.back() + 0.01);
    const double d0 = d.back(), t0 = t.back();
    for (int i = 0; i < 6; ++i) d.push_back(d0 + spots[i]), t.push_back(t0 + 0.03 - 0.0002 * (5 - i));
  }
  for (int j = 0; j < 17; ++j) d.push_back(d.back() + 1.0), t.push_back(t.back() + 0.01);
  const auto n = static_cast<Eigen::Index>(d.size());
  const Eigen::VectorXd dist = Eigen::Map<const Eigen::VectorXd>(d.data(), n), time = Eigen::Map<const Eigen::VectorXd>(t.data(), n);
  ASSERT_GT(max_neighbour_speed_ratio(line_at(dist), time / time(n - 1)), 100.0);  // raw: bursts
  const TimingResult r = clean_timing(line_at(dist), time);
  EXPECT_EQ(r.source, TimingSource::kPen) << r.note;
  EXPECT_TRUE(r.notice.empty()) << r.notice;
  expect_valid_parameter(r, n);
  EXPECT_TRUE(near_vec(r.u, dist / dist(n - 1), 1e-9));
}

TEST(Timing, RecordedBurstsHoldingMostOfTheTimeAreTimedByArcLength) {
  // hops2_bursty: 7 intervals between bursts' last samples, 6 of them holding a burst of 5-12
  // samples whose times were spread by arc length (step 3): 87% of the drawing's 1.12 s. Little of
  // the pen's timing is left: the stroke is timed by arc length throughout, with a notice for the
  // panel, and keeps the drawing's duration (the motion's own range).
  const test::RecordedStroke s = load_stroke("hops2_bursty");
  const Eigen::Index n = s.position.rows();
  const TimingResult r = clean_timing(s.position, s.delta_time);
  EXPECT_EQ(r.source, TimingSource::kArcLength) << r.note;
  expect_valid_parameter(r, n);
  const Eigen::VectorXd arc = cumulative_arc(s.position);
  EXPECT_TRUE(near_vec(r.u, arc / arc(n - 1), 1e-12));
  EXPECT_NE(r.note.find("6 bursts hold 87% of the drawing's time"), std::string::npos) << r.note;
  EXPECT_NE(r.notice.find("Timed by arc length"), std::string::npos) << r.notice;
  EXPECT_NE(r.notice.find("bursts (87%"), std::string::npos) << r.notice;
  EXPECT_NEAR(r.duration, s.delta_time(n - 1), 1e-9);
  // arc_bursty's bursts hold 59% of its time: arc length too; loops2_bursty's 47%: its pen timing.
  const test::RecordedStroke arc_bursty = load_stroke("arc_bursty"), loops = load_stroke("loops2_bursty");
  EXPECT_FALSE(clean_timing(arc_bursty.position, arc_bursty.delta_time).notice.empty());
  const TimingResult kept = clean_timing(loops.position, loops.delta_time);
  EXPECT_EQ(kept.source, TimingSource::kPen) << kept.note;
  EXPECT_TRUE(kept.notice.empty()) << kept.notice;
}

TEST(Timing, APauseKeepsItsTimeWhenBurstsHaveTheStrokeTimedByArcLength) {
  // Bursts of 6 samples every 0.15 s at constant speed (8 before, 8 after), and between them the
  // pen held nearly still for 1 s: one sample 0.01 along, alone, 1 s after the last burst (as
  // Blender 5.2 keeps a pause, its still samples dropped). The bursts hold 2.4 s of the 3.4: timed
  // by arc length, but the pause keeps its time (0.29 of it; by arc length alone it would take none).
  std::vector<double> d{0.0}, t{0.0};
  const auto bursts = [&](int count) {
    for (int k = 0; k < count; ++k) {
      const double d0 = d.back(), t0 = t.back();
      for (int i = 1; i <= 6; ++i) d.push_back(d0 + 0.5 * i), t.push_back(t0 + 0.15 - 0.0002 * (6 - i));
    }
  };
  bursts(8);
  const Eigen::Index pause_end = static_cast<Eigen::Index>(d.size());
  d.push_back(d.back() + 0.01), t.push_back(t.back() + 1.0);
  bursts(8);
  const auto n = static_cast<Eigen::Index>(d.size());
  const Eigen::VectorXd dist = Eigen::Map<const Eigen::VectorXd>(d.data(), n), time = Eigen::Map<const Eigen::VectorXd>(t.data(), n);
  const TimingResult r = clean_timing(line_at(dist), time);
  EXPECT_EQ(r.source, TimingSource::kArcLength) << r.note;
  expect_valid_parameter(r, n);
  EXPECT_NE(r.note.find("1 pause kept"), std::string::npos) << r.note;
  EXPECT_NEAR(r.u(pause_end) - r.u(pause_end - 1), 1.0 / time(n - 1), 0.02) << r.note;
  EXPECT_FALSE(r.notice.empty());
}

// hops2_bursty as a machine three times as loaded records it (redraws 0.45 s apart, as seen in
// Blender 4.3 on a busy machine): each recorded burst's samples wait for the third burst's time
// (their own ticks kept), so 3 bursts hold the stroke, the first the whole first hop.
test::RecordedStroke three_bursts_at_a_time(const test::RecordedStroke& s) {
  test::RecordedStroke out = s;
  const Eigen::Index n = s.position.rows();
  std::vector<Eigen::Index> last_of_burst;  // recorded bursts: steps under 5 ms inside
  for (Eigen::Index j = 1; j < n; ++j) {
    if (j == n - 1 || s.delta_time(j + 1) - s.delta_time(j) > 0.005) last_of_burst.push_back(j);
  }
  Eigen::Index from = 1;
  for (size_t b = 0; b < last_of_burst.size(); b += 3) {
    const Eigen::Index until = last_of_burst[std::min(b + 2, last_of_burst.size() - 1)];
    const double shift = s.delta_time(until) - s.delta_time(last_of_burst[b]);
    for (Eigen::Index j = from; j <= last_of_burst[b]; ++j) out.delta_time(j) += shift;
    // The second and third bursts' samples: at the third's time, their ticks after the first's.
    for (Eigen::Index j = last_of_burst[b] + 1; j <= until; ++j) {
      out.delta_time(j) = out.delta_time(j - 1) + 1e-4;
    }
    from = until + 1;
  }
  return out;
}

TEST(Timing, LongBurstsOfALoadedMachineAreRecognised) {
  // With three recorded bursts delivered at a time, the gaps are 2 of the 49 steps (a pause-like
  // rarity) and the first hop's 29 samples share one time: taken as drawn, the body would cross
  // the first hop in no time and wait out each gap as a pause. Recognised as bursts (ticks 0.1 ms,
  // 1% of the time, the gaps at 0.45 s), which hold all of the drawing's time: timed by arc length.
  const test::RecordedStroke s = three_bursts_at_a_time(load_stroke("hops2_bursty"));
  const Eigen::Index n = s.position.rows(), landing = 29;  // the first hop's landing: the cusp
  ASSERT_LT(s.delta_time(landing) - s.delta_time(1), 0.01);  // the first hop in one burst
  ASSERT_GT(s.delta_time(landing + 1) - s.delta_time(landing), 0.4);
  const TimingResult r = clean_timing(s.position, s.delta_time);
  EXPECT_EQ(r.source, TimingSource::kArcLength) << r.note;
  EXPECT_EQ(r.note.find("pause"), std::string::npos) << r.note;
  expect_valid_parameter(r, n);
  const Eigen::VectorXd arc = cumulative_arc(s.position);
  EXPECT_TRUE(near_vec(r.u, arc / arc(n - 1), 1e-12));
  EXPECT_GT(r.u(landing), 0.6);  // the first hop: 66% of the stroke's length
  EXPECT_FALSE(r.notice.empty());
}

// The recorded bursty strokes: groups of points sharing one time, a long first gap.
class RecordedTiming : public ::testing::TestWithParam<std::string> {};

TEST_P(RecordedTiming, DistinctPointsGetDistinctParameters) {
  const test::RecordedStroke s = load_stroke(GetParam());
  const TimingResult r = clean_timing(s.position, s.delta_time);
  ASSERT_EQ(r.source, test::recorded_timing_source(GetParam())) << r.note;
  int distinct = 0;
  for (Eigen::Index j = 1; j < s.position.rows(); ++j) {
    if ((s.position.row(j) - s.position.row(j - 1)).norm() > 0.0) {
      ++distinct;
      EXPECT_GT(r.u(j), r.u(j - 1)) << "zero-length jump of u between distinct samples " << j - 1 << " and " << j;
    }
  }
  EXPECT_GT(distinct, 10);
}

INSTANTIATE_TEST_SUITE_P(AllStrokes, RecordedTiming, ::testing::ValuesIn(test::recorded_stroke_names()));

class RecordedBurstyTiming : public ::testing::TestWithParam<std::string> {};

TEST_P(RecordedBurstyTiming, NeighbouringSpeedsStayBounded) {
  const test::RecordedStroke s = load_stroke(GetParam());
  // The fixture is bursty: the raw times give distinct points (nearly) no time at all, so the
  // speed jumps by orders of magnitude between neighbouring intervals.
  const Eigen::VectorXd raw_u = s.delta_time / s.delta_time(s.delta_time.size() - 1);
  EXPECT_GT(max_neighbour_speed_ratio(s.position, raw_u), 500.0);

  const TimingResult r = clean_timing(s.position, s.delta_time);
  ASSERT_EQ(r.source, test::recorded_timing_source(GetParam())) << r.note;
  Eigen::Index at = -1;
  const double ratio = max_neighbour_speed_ratio(s.position, r.u, &at);
  EXPECT_LT(ratio, 50.0) << "worst between the intervals before and after sample " << at;
  EXPECT_GT(r.samples_retimed, 0);
}

// The recorded steady strokes: an event every ~46 ms, the distance between events jumping, so the
// raw speed jumps 2.5-7x (and more) between neighbouring segments; cleaned, less than 2x (measured:
// 1.17x on arc_steady, 1.25x on hops2_steady, 1.61x on loops2_steady).
class RecordedSteadyTiming : public ::testing::TestWithParam<std::string> {};

TEST_P(RecordedSteadyTiming, SpeedJitterIsRemoved) {
  const test::RecordedStroke s = load_stroke(GetParam());
  const Eigen::Index n = s.position.rows();
  const Eigen::VectorXd raw_u = s.delta_time / s.delta_time(n - 1);
  EXPECT_GT(max_neighbour_speed_ratio(s.position, raw_u), 2.5);
  const TimingResult r = clean_timing(s.position, s.delta_time);
  ASSERT_EQ(r.source, TimingSource::kPen);
  EXPECT_EQ(r.note.find("pause"), std::string::npos) << "no pause drawn: " << r.note;
  Eigen::Index at = -1;
  EXPECT_LT(max_neighbour_speed_ratio(s.position, r.u, &at), 2.0) << "worst around sample " << at;
}

INSTANTIATE_TEST_SUITE_P(Steady, RecordedSteadyTiming, ::testing::Values("arc_steady", "hops2_steady", "loops2_steady"));

INSTANTIATE_TEST_SUITE_P(Bursty, RecordedBurstyTiming,
                         ::testing::Values("arc_bursty", "hops2_bursty", "loops2_bursty"));

// First interval 0.9 s, then steady 0.01 s steps, all over equal segments, n samples.
void expect_long_first_gap_retimed(int n) {
  const Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.0, (n - 1) * 0.05);
  Eigen::VectorXd t(n);
  t(0) = 0.0;
  for (int j = 1; j < n; ++j) t(j) = 0.9 + 0.01 * (j - 1);
  const Eigen::MatrixXd p = line_at(d);
  const Eigen::VectorXd raw = speeds(p, t / t(n - 1));
  ASSERT_GT(raw(1) / raw(0), 50.0);  // the fixture has a long first gap

  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  const Eigen::VectorXd v = speeds(p, r.u);
  std::vector<double> rest(v.data() + 1, v.data() + v.size());
  std::nth_element(rest.begin(), rest.begin() + static_cast<std::ptrdiff_t>(rest.size() / 2), rest.end());
  const double typical = rest[rest.size() / 2];
  // The first interval's speed comes within a factor of 2 of the others (raw: 90 times slower) ...
  EXPECT_LT(v(0), 2.0 * typical);
  EXPECT_GT(v(0), 0.5 * typical);
  // ... and the rest stays steady.
  for (Eigen::Index k = 1; k < v.size(); ++k) EXPECT_NEAR(v(k) / typical, 1.0, 1e-9);
  EXPECT_GT(r.samples_retimed, 0);
  // The drawing lasts as long as it took at its own speed: the re-timed first gap counts at the
  // steady 0.01 s a segment too, not as its recorded 0.9 s wait.
  EXPECT_NEAR(r.duration, 0.01 * (n - 1), 1e-9);
}

TEST(Timing, LongFirstGapIsRetimed) {
  expect_long_first_gap_retimed(30);
  expect_long_first_gap_retimed(100);
}

TEST(Timing, OrdinaryFirstIntervalIsNotRetimed) {
  // A first interval only 1.5 times slower than the rest is within the factor of 2: not re-timed.
  // Its extra 5 ms stay in the stroke (re-timing would take them out and move every later u);
  // as jitter within one sample they are spread over the first few samples only.
  const int n = 30;
  const Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.0, n - 1.0);
  Eigen::VectorXd t(n);
  t(0) = 0.0;
  for (int j = 1; j < n; ++j) t(j) = 0.015 + 0.01 * (j - 1);
  const Eigen::MatrixXd p = line_at(d);
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.note.find("first gap"), std::string::npos) << r.note;
  for (int j = 2 + static_cast<int>(kReachSegments); j < n; ++j) EXPECT_NEAR(r.u(j), t(j) / t(n - 1), 1e-12) << j;
  const Eigen::VectorXd v = speeds(p, r.u);
  EXPECT_LT(v(0), v(n - 2) / 1.1) << "slower at the start";
  EXPECT_GT(v(0), v(n - 2) / 1.5) << "the jitter filter spreads the first interval's extra time";
}

// A long first gap (0.9 s), then 0.01 s steps, the pen twice as fast over the second half of the
// stroke (n samples): the first interval is re-timed, and the later speed change must survive.
struct SpeedChangeRun {
  Eigen::VectorXd v;  // speed per u over each interval
  int half;           // the first interval of the fast half
};

SpeedChangeRun long_first_gap_then_speed_change(int n) {
  const int half = n / 2;
  Eigen::VectorXd d(n), t(n);
  d(0) = t(0) = 0.0;
  for (int j = 1; j < n; ++j) {
    d(j) = d(j - 1) + (j <= half ? 0.05 : 0.1);
    t(j) = 0.9 + 0.01 * (j - 1);
  }
  const Eigen::MatrixXd p = line_at(d);
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  return {speeds(p, r.u), half};
}

// The speed change kept: beyond the jitter filter's reach of the change (9 median segment lengths,
// the slow segments' length here: 9 slow segments, 4.5 fast ones, a segment more for the grid),
// each half keeps its own speed.
void expect_speed_change_kept(const SpeedChangeRun& run) {
  const Eigen::VectorXd& v = run.v;
  const double slow = v(1), fast = v(v.size() - 1);
  EXPECT_NEAR(fast / slow, 2.0, 1e-6);
  for (int k = 1; k < run.half - 10; ++k) EXPECT_NEAR(v(k) / slow, 1.0, 1e-6) << k;
  for (Eigen::Index k = run.half + 6; k < v.size(); ++k) EXPECT_NEAR(v(k) / fast, 1.0, 1e-6) << k;
  for (Eigen::Index k = 1; k < v.size(); ++k) {
    EXPECT_GE(v(k), slow * (1.0 - 1e-6)) << k;
    EXPECT_LE(v(k), fast * (1.0 + 1e-6)) << k;
  }
  EXPECT_LT(v(0), 2.0 * slow);
  EXPECT_GT(v(0), 0.5 * slow);
}

TEST(Timing, LongFirstGapKeepsLaterSpeedChanges) {
  // 100 samples, and 30, where the first gap is most of the stroke's duration (a burst threshold
  // taken from the mean step would then swallow every step and lose the speed change).
  for (const int n : {100, 30}) {
    SCOPED_TRACE(::testing::Message() << n << " samples");
    expect_speed_change_kept(long_first_gap_then_speed_change(n));
  }
}

TEST(Timing, PauseInSteadyDrawingIsKeptAsDrawn) {
  // Steady 0.01 s steps with one 1.5 s pause halfway, the pen twice as fast after it: a single
  // pause is not a burst pattern, so the timing is used as drawn (each half at one speed: nothing
  // for the jitter filter to do), the pause included.
  const int n = 60;
  Eigen::VectorXd d(n), t(n);
  d(0) = t(0) = 0.0;
  for (int j = 1; j < n; ++j) {
    d(j) = d(j - 1) + (j <= 30 ? 0.05 : 0.1);
    t(j) = t(j - 1) + (j == 30 ? 1.5 : 0.01);
  }
  const TimingResult r = clean_timing(line_at(d), t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  EXPECT_TRUE(near_vec(r.u, t / t(n - 1), 1e-12));
  EXPECT_NE(r.note.find("1 pause kept"), std::string::npos) << r.note;
}

TEST(Timing, PausesInJitteryDrawingKeepTheirTime) {
  // Jittery steady drawing (every other step 2.5x as long; the first near their mean, so that
  // step 4 leaves it) with two pauses: the pen creeping
  // 0.05 over 1.2 s, and held still for three events 0.4 s apart (coincident samples). Each pause
  // keeps its drawn duration, and so does every run between pauses (u at their ends is the drawn
  // time); inside the runs the jitter is gone.
  const int n = 90;
  Eigen::MatrixXd p(n, 2);
  Eigen::VectorXd t(n);
  std::vector<int> pause_ends;  // the samples at the end of a pause segment
  double along = 0.0, time = 0.0;
  for (int j = 0; j < n; ++j) {
    if (j > 0) {
      const bool creep = j == 30, still = j >= 60 && j < 63;
      along += still ? 0.0 : (creep ? 0.05 : 0.2);
      time += creep ? 1.2 : (still ? 0.4 : (j == 1 ? 0.0175 : 0.01 * (j % 2 ? 1.0 : 2.5)));
      if (creep || still) pause_ends.push_back(j);
    }
    p.row(j) << along, 0.1 * std::sin(along);
    t(j) = time;
  }
  ASSERT_GT(max_neighbour_speed_ratio(p, t / t(n - 1)), 2.4);
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  EXPECT_NE(r.note.find("4 pauses kept"), std::string::npos) << r.note;
  EXPECT_EQ(r.note.find("first gap"), std::string::npos) << r.note;
  for (const int j : pause_ends) {
    EXPECT_NEAR(r.u(j - 1), t(j - 1) / t(n - 1), 1e-12) << "start of the pause ending at " << j;
    EXPECT_NEAR(r.u(j), t(j) / t(n - 1), 1e-12) << "end of the pause ending at " << j;
  }
  // Jitter removed inside the runs (checked away from the pauses, which are themselves jumps).
  const Eigen::VectorXd v = speeds(p, r.u);
  for (Eigen::Index k = 1; k < v.size(); ++k) {
    bool near_pause = false;
    for (const int j : pause_ends) near_pause = near_pause || std::abs(k - (j - 1)) <= 1;
    if (!near_pause) {
      EXPECT_NEAR(v(k) / v(k - 1), 1.0, 0.05) << "segments " << k - 1 << " and " << k;
    }
  }
}

TEST(Timing, APausesTimeKeptWhenTheStillSamplesWereDropped) {
  // A stroke drawn in Blender 5.2's GUI by a simulated pen (xdotool: fast, 0.8 s held still at the
  // middle, slow), as Blender kept it: 13 samples, the still ones dropped, so the pause's time lands
  // on the one segment across the middle (y -1.06 to 1.01), which moves. That segment keeps its
  // share of the time (0.46 of the stroke's as drawn); smoothed with the rest it had 0.13, the
  // share of its length.
  const std::vector<double> y{-5.965, -7.582, -6.499, -5.528, -3.959, -3.13, -1.058, 1.011, 3.029, 3.909, 5.826, 6.723, 7.953};
  const std::vector<double> z{-1.274, -0.221, -0.952, -1.526, -2.274, -2.599, -3.009, -3.006, -2.602, -2.259, -1.31, -0.764, 0.134};
  const std::vector<double> tv{0.0, 0.0, 0.001, 0.148, 0.149, 0.149, 0.285, 1.46, 1.73, 1.867, 2.144, 2.28, 2.558};
  const int n = static_cast<int>(y.size());
  Eigen::MatrixXd p(n, 2);
  Eigen::VectorXd t(n);
  for (int j = 0; j < n; ++j) {
    p.row(j) << y[j], z[j];
    t(j) = tv[j];
  }
  const TimingResult r = clean_timing(p, t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  EXPECT_NE(r.note.find("1 pause kept"), std::string::npos) << r.note;
  EXPECT_GT(r.u(7) - r.u(6), 0.35) << r.note;
}

TEST(Timing, CumulativeTimesWithRareJitterAreRaisedNotSummed) {
  // Cumulative times, steady over equal segments, one of them a millisecond early: that value is
  // raised (not the whole series read as increments), so u stays within a step of the drawn times.
  const int n = 40;
  const Eigen::VectorXd steady = Eigen::VectorXd::LinSpaced(n, 0.0, 0.39);
  Eigen::VectorXd t = steady;
  t(20) = t(19) - 0.001;
  const TimingResult r = clean_timing(line_at(Eigen::VectorXd::LinSpaced(n, 0.0, 3.9)), t);
  EXPECT_EQ(r.source, TimingSource::kPen);
  expect_valid_parameter(r, n);
  EXPECT_TRUE(near_vec(r.u, steady / steady(n - 1), 1.5 / (n - 1)));
  // Read as increments, the same values would give a very different parameter.
  Eigen::VectorXd summed = t;
  for (Eigen::Index j = 1; j < n; ++j) summed(j) += summed(j - 1);
  EXPECT_GT((r.u - summed / summed(n - 1)).cwiseAbs().maxCoeff(), 0.2);
}

// ----- Errors ----------------------------------------------------------------------------------

TEST(Timing, TooFewPointsThrow) {
  EXPECT_THROW(clean_timing(Eigen::MatrixXd(0, 3), Eigen::VectorXd()), std::invalid_argument);
  EXPECT_THROW(clean_timing(Eigen::MatrixXd::Zero(1, 3), Eigen::VectorXd()), std::invalid_argument);
  EXPECT_THROW(clean_timing(Eigen::MatrixXd::Zero(1, 3), Eigen::VectorXd::Zero(1)), std::invalid_argument);
}

TEST(Timing, SizeMismatchThrows) {
  const Eigen::MatrixXd p = straight_line(5);
  EXPECT_THROW(clean_timing(p, Eigen::VectorXd::LinSpaced(4, 0.0, 1.0)), std::invalid_argument);
  EXPECT_THROW(clean_timing(p, Eigen::VectorXd::LinSpaced(6, 0.0, 1.0)), std::invalid_argument);
}

TEST(Timing, NonFinitePointsThrow) {
  for (const double b : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Eigen::MatrixXd p = straight_line(5);
    p(2, 1) = b;
    EXPECT_THROW(clean_timing(p, Eigen::VectorXd::LinSpaced(5, 0.0, 1.0)), std::invalid_argument);
    EXPECT_THROW(clean_timing(p, Eigen::VectorXd()), std::invalid_argument);
  }
}

TEST(Timing, CoincidentPointsThrowWithPenTiming) {
  const Eigen::MatrixXd p = Eigen::MatrixXd::Constant(5, 3, 1.25);
  EXPECT_THROW(clean_timing(p, Eigen::VectorXd::LinSpaced(5, 0.0, 1.0)), std::invalid_argument);
  EXPECT_THROW(clean_timing(p, Eigen::VectorXd::Zero(5)), std::invalid_argument);
}

TEST(Timing, CoincidentPointsThrowWithoutPenTiming) {
  // Whatever the timing: no pen timing, or non-finite pen timing.
  const Eigen::MatrixXd p = Eigen::MatrixXd::Constant(5, 3, 1.25);
  EXPECT_THROW(clean_timing(p, Eigen::VectorXd()), std::invalid_argument);
  Eigen::VectorXd nan_dt = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  nan_dt(2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(clean_timing(p, nan_dt), std::invalid_argument);
}

}  // namespace
}  // namespace sts

namespace sts {
namespace {

TEST(ArcLengthTiming, FollowsLengthWhateverTheSampling) {
  // Uneven samples along a straight line: u is the distance travelled over the length.
  Eigen::MatrixXd p(5, 2);
  p << 0, 0, 1, 0, 1.5, 0, 4, 0, 10, 0;
  const TimingResult r = arc_length_parameter(p);
  EXPECT_EQ(r.source, TimingSource::kArcLength);
  EXPECT_TRUE(r.u.isApprox((Eigen::VectorXd(5) << 0, 0.1, 0.15, 0.4, 1.0).finished(), 1e-15));
  EXPECT_THROW(arc_length_parameter(Eigen::MatrixXd::Zero(3, 2)), std::invalid_argument);
}

}  // namespace
// A pen held still between two bursts (issue 20, point 6): gui_test_live's pen as Blender 4.3 took it
// on a loaded machine, bursts about 0.3 s apart and, at the middle, a 1.04 s gap before a burst (the
// pen held 0.8 s). No event comes while the pen is still, so the gap's time beyond the usual one is
// a pause held at the burst's first segment, kept when the bursts then time the stroke by arc length.
TEST(Timing, APauseBeforeABurstIsKept) {
  const test::RecordedStroke s = test::load_stroke("pause_in_bursts");
  const Eigen::Index n = s.position.rows();
  Eigen::Index gap = 1;  // the sample the longest gap ends at
  for (Eigen::Index j = 2; j < n; ++j) {
    if (s.delta_time(j) - s.delta_time(j - 1) > s.delta_time(gap) - s.delta_time(gap - 1)) gap = j;
  }
  const double gap_seconds = s.delta_time(gap) - s.delta_time(gap - 1);
  ASSERT_GT(gap_seconds, 1.0);
  const TimingResult r = clean_timing(s.position, s.delta_time);
  EXPECT_EQ(r.source, TimingSource::kArcLength) << r.note;  // (bursts hold most of its time)
  EXPECT_NE(r.note.find("1 pause kept"), std::string::npos) << r.note;
  // The segment the gap ends at holds the pause: the gap less a usual burst interval (0.3-0.4 s).
  const double held = (r.u(gap) - r.u(gap - 1)) * r.duration;
  EXPECT_GT(held, gap_seconds - 0.45) << r.note;
  EXPECT_LT(held, gap_seconds) << r.note;
  // Every other segment moves: none takes a tenth of that.
  for (Eigen::Index j = 1; j < n; ++j) {
    if (j != gap) {
      EXPECT_LT((r.u(j) - r.u(j - 1)) * r.duration, 0.1 * held) << "segment " << j;
    }
  }
}

}  // namespace sts
