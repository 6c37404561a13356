// Looping key lines (KeyframedDloa with a period; bake.hpp: KeyLinesBase::period): the keys repeat
// every period, the line passes through each key at its time in every period, and the motion is C1
// across the seam from the last key to the next period's first (a flap); a loop shorter than the
// keys' span is refused.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

namespace sts {
namespace {

Points2 bent(double bend, double turn, int n = 7) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) {
    const double f = double(j) / (n - 1);
    p.row(j) << 2.0 * f * std::cos(turn) - bend * std::sin(3.0 * f) * std::sin(turn),
        2.0 * f * std::sin(turn) + bend * std::sin(3.0 * f) * std::cos(turn);
  }
  return p;
}

std::vector<KeyLine> flap() {
  return {{0.1, bent(0.0, 0.6)}, {0.2, bent(0.4, 0.1)}, {0.3, bent(-0.2, -0.5)}};
}

Eigen::VectorXd psi(const PolarLine& line) {
  Eigen::VectorXd v(2 * line.segments() + 2);
  v << line.angle, line.length, line.root;
  return v;
}

TEST(Loop, KeysRepeatEveryPeriodThroughEachKey) {
  const double period = 0.25;
  const KeyframedDloa loop(flap(), period);
  const KeyframedDloa once(flap());
  const Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  for (double t : {0.1, 0.2, 0.3}) {  // at each key's time, in this period and the next ones
    for (int k : {0, 1, 3}) EXPECT_TRUE(psi(loop.at(t + k * period, s)).isApprox(psi(once.at(t, s)), 1e-9)) << t << k;
  }
  for (double t : {0.0, 0.12, 0.27, 0.33, 0.9}) {
    EXPECT_TRUE(psi(loop.at(t, s)).isApprox(psi(loop.at(t + period, s)), 1e-9)) << t;
    EXPECT_TRUE(psi(loop.at(t, s)).isApprox(psi(loop.at(t - 2 * period, s)), 1e-9)) << t;
  }
  // Between the last key (0.3) and the next first (0.35) the line moves on: no hold at the seam.
  EXPECT_GT((psi(loop.at(0.325, s)) - psi(loop.at(0.3, s))).norm(), 1e-3);
}

TEST(Loop, TheMotionIsC1AcrossTheSeam) {
  const double period = 0.25;
  const KeyframedDloa loop(flap(), period);
  const Eigen::VectorXd s = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  const double h = 1e-6;
  for (double seam : {0.1 + period, 0.1 + 2 * period, 0.3}) {  // the first key of a period, and the last
    const Eigen::VectorXd left = (psi(loop.at(seam, s)) - psi(loop.at(seam - h, s))) / h;
    const Eigen::VectorXd right = (psi(loop.at(seam + h, s)) - psi(loop.at(seam, s))) / h;
    EXPECT_LT((left - right).cwiseAbs().maxCoeff(), 1e-3 * (1.0 + left.cwiseAbs().maxCoeff())) << seam;
  }
}

TEST(Loop, ALoopShorterThanTheKeysIsRefused) {
  EXPECT_THROW(KeyframedDloa(flap(), 0.19), std::invalid_argument);  // (the keys span 0.2)
  EXPECT_THROW(KeyframedDloa(flap(), -1.0), std::invalid_argument);
  EXPECT_NO_THROW(KeyframedDloa(flap(), 0.21));
}

}  // namespace
}  // namespace sts
