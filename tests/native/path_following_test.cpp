// Path following (path_following.hpp): the sliding window w(s, t) = (1 - b) t + b s over the
// stroke's parameter, the line of action x(s, t) = c(w(s, t)), and the body length ratio b.
#include "spacetime_sketch/path_following.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "spacetime_sketch/timing.hpp"
#include "test_util.hpp"

namespace sts {
namespace {

using test::near_vec;

// A straight stroke from a to b with n samples at uneven spacing, parameterised by the index.
Polyline2 straight_stroke(const Vec2& a, const Vec2& b, int n) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) {
    const double f = double(j) / (n - 1);
    const double g = f * f * (3.0 - 2.0 * f);  // uneven but monotone spacing
    p.row(j) = ((1.0 - g) * a + g * b).transpose();
  }
  return Polyline2(p, index_parameter(n));
}

TEST(PathFollowing, WindowCoversTheStartAtZeroAndTheEndAtOne) {
  for (const double b : {0.05, 0.3, 0.5, 0.9}) {
    EXPECT_DOUBLE_EQ(PathFollowing::window(0.0, 0.0, b), 0.0);
    EXPECT_DOUBLE_EQ(PathFollowing::window(1.0, 0.0, b), b);
    EXPECT_DOUBLE_EQ(PathFollowing::window(0.0, 1.0, b), 1.0 - b);
    EXPECT_DOUBLE_EQ(PathFollowing::window(1.0, 1.0, b), 1.0);
    for (double t = 0.0; t <= 1.0 + 1e-12; t += 0.125) {
      // The body spans a window of width b that lies in [0, 1] and slides at the rate 1 - b.
      const double lo = PathFollowing::window(0.0, t, b), hi = PathFollowing::window(1.0, t, b);
      EXPECT_NEAR(hi - lo, b, 1e-15);
      EXPECT_NEAR(lo, (1.0 - b) * t, 1e-15);
      EXPECT_GE(lo, 0.0);
      EXPECT_LE(hi, 1.0 + 1e-15);
      for (double s = 0.0; s <= 1.0 + 1e-12; s += 0.25) {
        const double w = PathFollowing::window(s, t, b);
        EXPECT_NEAR(w, lo + b * s, 1e-15);  // linear in s
        EXPECT_GE(w, lo - 1e-15);
        EXPECT_LE(w, hi + 1e-15);
      }
    }
  }
}

TEST(PathFollowing, AtIsTheStrokeAtTheWindow) {
  const Points2 p = (Points2(4, 2) << 0.0, 0.0, 2.0, 1.0, 3.0, -1.0, 5.0, 0.5).finished();
  const Polyline2 stroke(p, (Eigen::VectorXd(4) << 0.0, 0.1, 0.6, 1.0).finished());
  const double b = 0.35;
  const PathFollowing dloa(stroke, b);
  EXPECT_DOUBLE_EQ(dloa.body_ratio(), b);
  for (double t = 0.0; t <= 1.0; t += 0.1) {
    for (double s = 0.0; s <= 1.0; s += 0.2) {
      EXPECT_TRUE(near_vec(dloa.at(s, t), stroke.at((1.0 - b) * t + b * s), 1e-15));
    }
  }
  // At t = 0 the body's base is the stroke's start, at t = 1 its end is the stroke's end.
  EXPECT_TRUE(near_vec(dloa.at(0.0, 0.0), p.row(0).transpose(), 0.0));
  EXPECT_TRUE(near_vec(dloa.at(1.0, 1.0), p.row(3).transpose(), 0.0));
}

TEST(PathFollowing, StraightStrokeWithIndexTimingMovesMonotonically) {
  const Vec2 a(-2.0, 1.0), e(6.0, 4.0);
  const Vec2 dir = (e - a).normalized();
  const Polyline2 stroke = straight_stroke(a, e, 17);
  const PathFollowing dloa(stroke, 0.3);
  for (const double s : {0.0, 0.2, 0.5, 0.8, 1.0}) {
    double previous = -std::numeric_limits<double>::infinity();
    for (int f = 0; f <= 40; ++f) {
      const double t = f / 40.0;
      const Vec2 x = dloa.at(s, t);
      const double along = (x - a).dot(dir);
      EXPECT_LT(std::abs((x - a).dot(Vec2(-dir.y(), dir.x()))), 1e-12) << "stays on the line";
      EXPECT_GE(along, previous - 1e-12) << "s " << s << " t " << t;
      previous = along;
    }
  }
  // From the start (the body's base at t = 0) to the end (the body's tip at t = 1).
  EXPECT_TRUE(near_vec(dloa.at(0.0, 0.0), a, 1e-15));
  EXPECT_TRUE(near_vec(dloa.at(1.0, 1.0), e, 1e-15));
  // The body line itself runs from base to tip at every time.
  for (int f = 0; f <= 10; ++f) {
    const double t = f / 10.0;
    EXPECT_GT((dloa.at(1.0, t) - dloa.at(0.0, t)).dot(dir), 0.0);
  }
}

TEST(PathFollowing, EvenStraightStrokeIsAnAffineMap) {
  // Evenly spaced samples with index timing: c(u) = a + u (e - a), so x(s, t) = a + w(s, t) (e - a).
  const int n = 9;
  const Vec2 a(1.0, -1.0), e(4.0, 3.0);
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) p.row(j) = (a + (double(j) / (n - 1)) * (e - a)).transpose();
  const PathFollowing dloa(Polyline2(p, index_parameter(n)), 0.4);
  for (double t = 0.0; t <= 1.0; t += 0.05) {
    for (double s = 0.0; s <= 1.0; s += 0.1) {
      EXPECT_TRUE(near_vec(dloa.at(s, t), a + (0.6 * t + 0.4 * s) * (e - a), 1e-14));
    }
  }
}

TEST(PathFollowing, SetStrokeReplacesTheStroke) {
  PathFollowing dloa(straight_stroke(Vec2(0.0, 0.0), Vec2(1.0, 0.0), 5), 0.5);
  dloa.set_stroke(straight_stroke(Vec2(0.0, 2.0), Vec2(0.0, 3.0), 5));
  EXPECT_TRUE(near_vec(dloa.at(0.0, 0.0), Vec2(0.0, 2.0), 1e-15));
  EXPECT_TRUE(near_vec(dloa.at(1.0, 1.0), Vec2(0.0, 3.0), 1e-15));
  EXPECT_DOUBLE_EQ(dloa.body_ratio(), 0.5);
}

TEST(PathFollowing, BodyRatioOutsideTheOpenIntervalThrows) {
  const Polyline2 s = straight_stroke(Vec2(0.0, 0.0), Vec2(1.0, 0.0), 4);
  for (const double b : {0.0, 1.0, -0.2, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(PathFollowing(s, b), std::invalid_argument) << b;
  }
  EXPECT_NO_THROW(PathFollowing(s, 0.999));
}

// ----- Body ratio ------------------------------------------------------------------------------

TEST(BodyRatio, ProjectedBodyLengthOverStrokeLength) {
  // Body: (0, 0) -> (1, 0) -> (1, 1), length 2. Stroke: 3-4-5 and back, length 5 + 3 = 8.
  const Points2 body = (Points2(3, 2) << 0.0, 0.0, 1.0, 0.0, 1.0, 1.0).finished();
  const Points2 sp = (Points2(3, 2) << 10.0, 10.0, 13.0, 14.0, 13.0, 11.0).finished();
  const Polyline2 stroke(sp, index_parameter(3));
  EXPECT_DOUBLE_EQ(body_ratio(body, stroke), 0.25);
  // The stroke's parameter does not matter, only its length.
  EXPECT_DOUBLE_EQ(body_ratio(body, Polyline2(sp, (Eigen::VectorXd(3) << 0.0, 0.9, 1.0).finished())), 0.25);
  // Nor does where the body is: a moved and turned body gives the same ratio.
  Points2 moved(3, 2);
  const Eigen::Rotation2Dd r(0.7);
  for (int j = 0; j < 3; ++j) moved.row(j) = (r * body.row(j).transpose() + Vec2(-5.0, 2.0)).transpose();
  EXPECT_NEAR(body_ratio(moved, stroke), 0.25, 1e-15);
}

TEST(BodyRatio, BodyLongerThanStrokeThrows) {
  const Polyline2 stroke = straight_stroke(Vec2(0.0, 0.0), Vec2(2.0, 0.0), 5);
  const Points2 equal = (Points2(2, 2) << 0.0, 0.0, 0.0, 2.0).finished();
  const Points2 longer = (Points2(3, 2) << 0.0, 0.0, 1.5, 0.0, 1.5, 1.0).finished();
  EXPECT_THROW(body_ratio(equal, stroke), std::invalid_argument);
  EXPECT_THROW(body_ratio(longer, stroke), std::invalid_argument);
  const Points2 shorter = (Points2(2, 2) << 0.0, 0.0, 0.0, 1.99).finished();
  EXPECT_NEAR(body_ratio(shorter, stroke), 0.995, 1e-15);
}

TEST(BodyRatio, BodyProjectedToAPointThrows) {
  const Polyline2 stroke = straight_stroke(Vec2(0.0, 0.0), Vec2(2.0, 0.0), 5);
  const Points2 point = Points2::Constant(4, 2, 0.5);
  EXPECT_THROW(body_ratio(point, stroke), std::invalid_argument);
  EXPECT_THROW(body_ratio(Points2::Zero(1, 2), stroke), std::invalid_argument);  // a single joint has no length
}

TEST(BodyRatio, StrokeWithoutLengthThrows) {
  const Polyline2 stroke(Points2::Constant(3, 2, 1.0), index_parameter(3));
  const Points2 body = (Points2(2, 2) << 0.0, 0.0, 0.0, 1.0).finished();
  EXPECT_THROW(body_ratio(body, stroke), std::invalid_argument);
}

}  // namespace
}  // namespace sts
