// Sparse Bézier keys (key_fit.hpp): the Hermite evaluation against an independent Bézier evaluation
// of the written handles (de Casteljau, x(t) = frame solved), the handles' shape, the slopes against
// an independent least-squares solve, and fits within tolerance for analytic motions (sine,
// polynomials, kinks, constants, tiny ranges, a toy two-link planar arm seen through its joints).
#include "spacetime_sketch/key_fit.hpp"

#include <gtest/gtest.h>

#include <Eigen/QR>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include "test_util.hpp"

namespace sts {
namespace {

using test::near_mat;

constexpr double kPi = std::numbers::pi;

// Dense channels from a function of (frame, channel).
template <class Fn>
Channels channels(int frames, int count, Fn fn) {
  Channels d(frames, count);
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < count; ++c) d(f, c) = fn(f, c);
  }
  return d;
}

// Sines of different periods, phases and amplitudes, one per channel.
Channels sines(int frames, int count) {
  return channels(frames, count, [](int f, int c) {
    const double period = 90.0 + 17.0 * c;
    return (0.5 + 0.1 * c) * std::sin(2.0 * kPi * f / period + 0.7 * c);
  });
}

// Every structural property of a fit, and its error measured here, independently of the fit's own
// reconstruction: max over frames and channels of |evaluate_hermite(keys) - dense|.
double check_fit(const Channels& dense, const KeyFitResult& r) {
  const int frames = static_cast<int>(dense.rows());
  const std::vector<int>& k = r.keys.frames;
  EXPECT_FALSE(k.empty());
  EXPECT_EQ(k.front(), 0);
  EXPECT_EQ(k.back(), frames - 1);
  for (size_t j = 1; j < k.size(); ++j) EXPECT_LT(k[j - 1], k[j]);
  EXPECT_EQ(r.keys.value.rows(), static_cast<Eigen::Index>(k.size()));
  EXPECT_EQ(r.keys.slope.rows(), static_cast<Eigen::Index>(k.size()));
  for (size_t j = 0; j < k.size(); ++j) {
    EXPECT_EQ(r.keys.value.row(static_cast<Eigen::Index>(j)), dense.row(k[j])) << "value of key " << j;
  }
  const Channels curve = evaluate_hermite(r.keys, frames);
  EXPECT_EQ(curve, r.reconstruction) << "max diff " << (curve - r.reconstruction).cwiseAbs().maxCoeff();
  return (curve - dense).cwiseAbs().maxCoeff();
}

// ---------------------------------------------------------------------------------------------
// Independent Bézier evaluation: the four control points of each segment from handles(), x(t) =
// frame solved by bisection (x is increasing for handles inside the interval), y by de Casteljau.

double de_casteljau(double p0, double p1, double p2, double p3, double t) {
  const double a = p0 + t * (p1 - p0), b = p1 + t * (p2 - p1), c = p2 + t * (p3 - p2);
  const double d = a + t * (b - a), e = b + t * (c - b);
  return d + t * (e - d);
}

double bezier_at(double x0, double x1, double x2, double x3, double y0, double y1, double y2, double y3, double x) {
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 200 && hi - lo > 0.0; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (de_casteljau(x0, x1, x2, x3, mid) < x ? lo : hi) = mid;
  }
  const double t = 0.5 * (lo + hi);
  return de_casteljau(y0, y1, y2, y3, t);
}

Channels bezier_evaluation(const BezierKeys& keys, int frames) {
  const BezierHandles hd = handles(keys);
  Channels out(frames, keys.value.cols());
  for (size_t j = 0; j < keys.frames.size(); ++j) {
    const auto a = static_cast<Eigen::Index>(j);
    out.row(keys.frames[j]) = keys.value.row(a);
    if (j + 1 == keys.frames.size()) break;
    const double xa = keys.frames[j], xb = keys.frames[j + 1];
    for (int f = keys.frames[j] + 1; f < keys.frames[j + 1]; ++f) {
      for (Eigen::Index c = 0; c < keys.value.cols(); ++c) {
        out(f, c) = bezier_at(xa, hd.right_frame(a), hd.left_frame(a + 1), xb, keys.value(a, c), hd.right_value(a, c),
                              hd.left_value(a + 1, c), keys.value(a + 1, c), f);
      }
    }
  }
  return out;
}

BezierKeys random_keys(std::mt19937& rng, int frames, int count) {
  BezierKeys keys;
  std::uniform_int_distribution<int> gap(1, 9);
  for (int f = 0; f < frames - 1; f += gap(rng)) keys.frames.push_back(f);
  keys.frames.push_back(frames - 1);
  const auto k = static_cast<Eigen::Index>(keys.frames.size());
  std::uniform_real_distribution<double> v(-2.0, 2.0), m(-0.5, 0.5);
  keys.value = Channels::NullaryExpr(k, count, [&] { return v(rng); });
  keys.slope = Channels::NullaryExpr(k, count, [&] { return m(rng); });
  return keys;
}

TEST(KeyFitHermite, EqualsBlendersBezierOfTheWrittenHandles) {
  std::mt19937 rng(4105);
  for (int trial = 0; trial < 20; ++trial) {
    const int frames = 2 + trial * 7;
    const BezierKeys keys = random_keys(rng, frames, 3);
    EXPECT_TRUE(near_mat(evaluate_hermite(keys, frames), bezier_evaluation(keys, frames), 1e-12)) << "trial " << trial;
  }
}

TEST(KeyFitHermite, OneKeyIsItsValue) {
  BezierKeys keys;
  keys.frames = {0};
  keys.value = Channels::Constant(1, 2, 0.25);
  keys.slope = Channels::Constant(1, 2, 3.0);
  EXPECT_EQ(evaluate_hermite(keys, 1), keys.value);
  const BezierHandles hd = handles(keys);
  EXPECT_DOUBLE_EQ(hd.left_frame(0), -1.0 / 3.0);
  EXPECT_DOUBLE_EQ(hd.right_frame(0), 1.0 / 3.0);
}

TEST(KeyFitHandles, AlignedAtOneThirdOfEachInterval) {
  std::mt19937 rng(77);
  const BezierKeys keys = random_keys(rng, 60, 4);
  const BezierHandles hd = handles(keys);
  const size_t k = keys.frames.size();
  for (size_t j = 0; j < k; ++j) {
    const auto r = static_cast<Eigen::Index>(j);
    const double f = keys.frames[j];
    const double dl = j > 0 ? f - keys.frames[j - 1] : keys.frames[1] - f;
    const double dr = j + 1 < k ? keys.frames[j + 1] - f : f - keys.frames[j - 1];
    EXPECT_NEAR(hd.left_frame(r), f - dl / 3.0, 1e-12);
    EXPECT_NEAR(hd.right_frame(r), f + dr / 3.0, 1e-12);
    for (Eigen::Index c = 0; c < keys.value.cols(); ++c) {
      // Both handles on the line through the key with the key's slope: aligned, and the slope is
      // what Blender's curve has at the key.
      EXPECT_NEAR((hd.right_value(r, c) - keys.value(r, c)) / (hd.right_frame(r) - f), keys.slope(r, c), 1e-12);
      EXPECT_NEAR((keys.value(r, c) - hd.left_value(r, c)) / (f - hd.left_frame(r)), keys.slope(r, c), 1e-12);
    }
  }
}

TEST(KeyFitHermite, RejectsKeysThatDoNotSpanTheFrames) {
  BezierKeys keys;
  keys.frames = {0, 5, 5, 9};
  keys.value = Channels::Zero(4, 1);
  keys.slope = Channels::Zero(4, 1);
  EXPECT_THROW(evaluate_hermite(keys, 10), std::invalid_argument);
  keys.frames = {0, 5, 7, 9};
  EXPECT_THROW(evaluate_hermite(keys, 12), std::invalid_argument);
  keys.frames = {1, 5, 7, 9};
  EXPECT_THROW(evaluate_hermite(keys, 10), std::invalid_argument);
  keys.frames = {0, 9};
  EXPECT_THROW(evaluate_hermite(keys, 10), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Fits in channel space.

KeyFitResult fit(const Channels& dense, double tolerance, const KeyFitOptions& options = {}) {
  return fit_keys(dense, channel_max_abs_error(dense), tolerance, options);
}

TEST(KeyFit, SineWithinToleranceWithFourTimesFewerKeys) {
  const Channels dense = sines(250, 5);
  for (double tolerance : {1e-2, 1e-3, 1e-4}) {
    const KeyFitResult r = fit(dense, tolerance);
    const double err = check_fit(dense, r);
    EXPECT_LE(err, tolerance);
    EXPECT_DOUBLE_EQ(r.max_error, err);
    if (tolerance >= 1e-3) {
      EXPECT_LE(4 * r.keys.frames.size(), 250u) << r.keys.frames.size() << " keys at tolerance " << tolerance;
    }
  }
}

TEST(KeyFit, SineWithJitterBelowTheToleranceStillSparse) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> jitter(-2e-4, 2e-4);
  Channels dense = sines(250, 3);
  for (Eigen::Index j = 0; j < dense.size(); ++j) dense.data()[j] += jitter(rng);
  const KeyFitResult r = fit(dense, 2e-3);
  EXPECT_LE(check_fit(dense, r), 2e-3);
  EXPECT_LE(4 * r.keys.frames.size(), 250u) << r.keys.frames.size() << " keys";
}

TEST(KeyFit, ToleranceZeroKeysEveryFrameAndIsExact) {
  const Channels dense = sines(120, 3);
  const KeyFitResult r = fit(dense, 0.0);
  EXPECT_EQ(r.keys.frames.size(), 120u);
  EXPECT_EQ(check_fit(dense, r), 0.0);
}

TEST(KeyFit, CubicNeedsOnlyTheEndsWithItsOwnSlopes) {
  // A cubic is a Hermite segment: least-squares slopes must find its derivative exactly.
  const int frames = 80;
  const auto p = [](double t, int c) { return (c + 1) * (0.3 - 0.02 * t + 1.5e-3 * t * t - 1.7e-5 * t * t * t); };
  const auto dp = [](double t, int c) { return (c + 1) * (-0.02 + 3e-3 * t - 5.1e-5 * t * t); };
  const Channels dense = channels(frames, 2, [&](int f, int c) { return p(f, c); });
  const KeyFitResult r = fit(dense, 1e-9);
  EXPECT_LE(check_fit(dense, r), 1e-9);
  ASSERT_EQ(r.keys.frames.size(), 2u);
  for (int c = 0; c < 2; ++c) {
    EXPECT_NEAR(r.keys.slope(0, c), dp(0.0, c), 1e-9);
    EXPECT_NEAR(r.keys.slope(1, c), dp(frames - 1.0, c), 1e-9);
  }
}

TEST(KeyFit, QuinticWithinTolerance) {
  const Channels dense = channels(200, 3, [](int f, int c) {
    const double t = f / 199.0 - 0.4 - 0.1 * c;
    return 2.0 * t * t * t * t * t - t * t * t + 0.5 * t;
  });
  for (double tolerance : {1e-3, 1e-5}) {
    const KeyFitResult r = fit(dense, tolerance);
    EXPECT_LE(check_fit(dense, r), tolerance);
    EXPECT_LE(4 * r.keys.frames.size(), 200u) << r.keys.frames.size() << " keys at " << tolerance;
  }
}

TEST(KeyFit, KinkConvergesWithFewKeys) {
  // |t - c|: a bounce's contact. Two straight pieces need keys at the kink (or both sides of it).
  for (double c : {100.0, 100.4, 37.5, 0.5, 248.0}) {
    const Channels dense = channels(250, 2, [&](int f, int ch) { return (ch + 1) * std::abs(f - c) / 50.0; });
    for (double tolerance : {1e-2, 1e-4, 0.0}) {
      const KeyFitResult r = fit(dense, tolerance);
      EXPECT_LE(check_fit(dense, r), tolerance + 1e-12) << "kink at " << c;
      if (tolerance > 0.0) {
        EXPECT_LE(r.keys.frames.size(), 8u) << "kink at " << c << ", tolerance " << tolerance;
      }
    }
  }
}

TEST(KeyFit, SmoothAndKinkedChannelsShareTheirKeys) {
  const Channels dense = channels(250, 3, [](int f, int c) {
    if (c == 0) return std::sin(f / 30.0);
    if (c == 1) return std::abs(f - 123.3) / 40.0;
    return 0.7;
  });
  const KeyFitResult r = fit(dense, 1e-3);
  EXPECT_LE(check_fit(dense, r), 1e-3);
  EXPECT_LE(4 * r.keys.frames.size(), 250u);
}

TEST(KeyFit, ConstantIsTwoFlatKeys) {
  const Channels dense = Channels::Constant(250, 4, -1.25);
  const KeyFitResult r = fit(dense, 1e-14);
  EXPECT_LE(check_fit(dense, r), 1e-14);
  ASSERT_EQ(r.keys.frames.size(), 2u);
  EXPECT_LE(r.keys.slope.cwiseAbs().maxCoeff(), 1e-15);
}

TEST(KeyFit, TwoFramesAndOneFrame) {
  Channels two(2, 3);
  two << 1.0, 2.0, 3.0, -1.0, 0.5, 3.0;
  KeyFitResult r = fit(two, 0.0);
  EXPECT_EQ(check_fit(two, r), 0.0);
  EXPECT_EQ(r.keys.frames, (std::vector<int>{0, 1}));
  // Nothing between the keys: the secant slopes.
  EXPECT_TRUE(near_mat(r.keys.slope.row(0), (two.row(1) - two.row(0)), 1e-12));

  const Channels one = Channels::Constant(1, 2, 4.0);
  r = fit(one, 0.0);
  EXPECT_EQ(check_fit(one, r), 0.0);
  EXPECT_EQ(r.keys.frames, (std::vector<int>{0}));
}

TEST(KeyFit, ForcedFramesAreKeys) {
  const Channels dense = sines(100, 2);
  KeyFitOptions options;
  options.forced_frames = {57, 13, 13, 99, 0};
  const KeyFitResult r = fit(dense, 1e-2, options);
  EXPECT_LE(check_fit(dense, r), 1e-2);
  for (int f : {0, 13, 57, 99}) {
    EXPECT_NE(std::find(r.keys.frames.begin(), r.keys.frames.end(), f), r.keys.frames.end()) << f;
  }
}

// Key i's slope must be the least-squares slope over its two segments with its neighbours' slopes
// free, solved here by QR on the full design matrix. Keys 30 and 31 are neighbours one frame apart:
// no frame between them, so each one's slope comes from its other side alone.
TEST(KeyFit, SlopesAreLeastSquaresOverTheNeighbouringSegments) {
  const Channels dense = channels(60, 2, [](int f, int c) { return std::sin(f / (7.0 + 3.0 * c)) + 0.01 * f; });
  KeyFitOptions options;
  options.forced_frames = {9, 14, 30, 31, 47};
  const KeyFitResult r = fit(dense, std::numeric_limits<double>::infinity(), options);
  const std::vector<int> k = r.keys.frames;
  ASSERT_EQ(k, (std::vector<int>{0, 9, 14, 30, 31, 47, 59}));
  for (size_t i = 0; i < k.size(); ++i) {
    // Unknowns: slopes of the keys in the window (prev, i, next), those that exist.
    std::vector<int> unknown;
    if (i > 0) unknown.push_back(k[i - 1]);
    unknown.push_back(k[i]);
    if (i + 1 < k.size()) unknown.push_back(k[i + 1]);
    const int first = unknown.front(), last = unknown.back();
    const int rows = last - first - static_cast<int>(unknown.size()) + 1;
    Eigen::MatrixXd design = Eigen::MatrixXd::Zero(rows, static_cast<Eigen::Index>(unknown.size()));
    Eigen::MatrixXd target(rows, 2);
    int row = 0;
    for (size_t s = 0; s + 1 < unknown.size(); ++s) {
      const int a = unknown[s], b = unknown[s + 1];
      const double h = b - a;
      for (int f = a + 1; f < b; ++f, ++row) {
        const double t = (f - a) / h;
        const double h00 = 2 * t * t * t - 3 * t * t + 1, h01 = -2 * t * t * t + 3 * t * t;
        design(row, static_cast<Eigen::Index>(s)) = h * (t * t * t - 2 * t * t + t);
        design(row, static_cast<Eigen::Index>(s + 1)) = h * (t * t * t - t * t);
        target.row(row) = dense.row(f) - h00 * dense.row(a) - h01 * dense.row(b);
      }
    }
    const Eigen::MatrixXd m = design.colPivHouseholderQr().solve(target);
    const Eigen::Index own = i > 0 ? 1 : 0;
    for (int c = 0; c < 2; ++c) {
      EXPECT_NEAR(r.keys.slope(static_cast<Eigen::Index>(i), c), m(own, c), 1e-12) << "key " << k[i] << " channel " << c;
    }
  }
}

TEST(KeyFit, TheCurveDependsOnTheKeyFramesOnly) {
  // Refined keys, then the same frames forced with nothing to refine: bit-identical slopes, so the
  // order of insertions leaves no trace. And a second fit is identical.
  const Channels dense = channels(250, 4, [](int f, int c) { return std::sin(f / 20.0 + c) + std::abs(f - 80.5) / 90.0; });
  const KeyFitResult r = fit(dense, 1e-3);
  KeyFitOptions options;
  options.forced_frames = r.keys.frames;
  const KeyFitResult again = fit(dense, std::numeric_limits<double>::infinity(), options);
  EXPECT_EQ(again.keys.frames, r.keys.frames);
  EXPECT_EQ(again.keys.slope, r.keys.slope);
  const KeyFitResult twice = fit(dense, 1e-3);
  EXPECT_EQ(twice.keys.frames, r.keys.frames);
  EXPECT_EQ(twice.keys.slope, r.keys.slope);
  EXPECT_EQ(twice.reconstruction, r.reconstruction);
}

// ---------------------------------------------------------------------------------------------
// A toy two-link planar arm: channels are the two joint angles (the second relative), the error is
// the largest distance of the elbow and the tip from where the dense angles put them, over the arm's
// length, as the bake's screen-space error is.

struct ArmJoints {
  Vec2 elbow, tip;
};

ArmJoints arm(double a0, double a1) {
  const double l0 = 1.0, l1 = 0.6;
  const Vec2 elbow(l0 * std::cos(a0), l0 * std::sin(a0));
  return {elbow, elbow + Vec2(l1 * std::cos(a0 + a1), l1 * std::sin(a0 + a1))};
}

double arm_error(const Channels& dense, int f, double a0, double a1) {
  const ArmJoints want = arm(dense(f, 0), dense(f, 1)), got = arm(a0, a1);
  return std::max((want.elbow - got.elbow).norm(), (want.tip - got.tip).norm()) / 1.6;
}

TEST(KeyFit, TwoLinkArmWithinToleranceOfItsLength) {
  // A swing with a bounce in the second joint (a kink at frame 140.3).
  const Channels dense = channels(250, 2, [](int f, int c) {
    return c == 0 ? 0.8 * std::sin(f / 35.0) : 0.5 - std::abs(f - 140.3) / 120.0 + 0.2 * std::cos(f / 17.0);
  });
  int calls = 0;
  const KeyFitError err = [&](int first, const Eigen::Ref<const Channels>& block) {
    ++calls;
    Eigen::VectorXd e(block.rows());
    for (Eigen::Index j = 0; j < block.rows(); ++j) e(j) = arm_error(dense, first + static_cast<int>(j), block(j, 0), block(j, 1));
    return e;
  };
  for (double tolerance : {1e-2, 1e-3}) {
    const KeyFitResult r = fit_keys(dense, err, tolerance);
    check_fit(dense, r);
    const Channels curve = evaluate_hermite(r.keys, 250);
    double worst = 0.0;
    for (int f = 0; f < 250; ++f) worst = std::max(worst, arm_error(dense, f, curve(f, 0), curve(f, 1)));
    EXPECT_LE(worst, tolerance);
    EXPECT_DOUBLE_EQ(r.max_error, worst);
    EXPECT_EQ(r.error_calls, calls);
    EXPECT_LE(4 * r.keys.frames.size(), 250u) << r.keys.frames.size() << " keys at " << tolerance;
    calls = 0;
  }
}

TEST(KeyFit, BadInputIsRefused) {
  const Channels dense = sines(20, 2);
  EXPECT_THROW(fit(dense, -1.0), std::invalid_argument);
  EXPECT_THROW(fit(dense, std::nan("")), std::invalid_argument);
  Channels bad = dense;
  bad(3, 1) = std::nan("");
  EXPECT_THROW(fit(bad, 1e-3), std::invalid_argument);
  EXPECT_THROW(fit(Channels(0, 2), 1e-3), std::invalid_argument);
  KeyFitOptions options;
  options.forced_frames = {20};
  EXPECT_THROW(fit(dense, 1e-3, options), std::invalid_argument);
  const KeyFitError short_error = [](int, const Eigen::Ref<const Channels>& block) {
    return Eigen::VectorXd::Zero(block.rows() - 1).eval();
  };
  EXPECT_THROW(fit_keys(dense, short_error, 1e-3), std::invalid_argument);
  const KeyFitError negative = [](int, const Eigen::Ref<const Channels>& block) {
    return Eigen::VectorXd::Constant(block.rows(), -1.0).eval();
  };
  EXPECT_THROW(fit_keys(dense, negative, 1e-3), std::invalid_argument);
}

}  // namespace
}  // namespace sts
