#include "spacetime_sketch/timing.hpp"

#include <gtest/gtest.h>

namespace sts {
namespace {

Eigen::MatrixXd straight_line(int n) {
  Eigen::MatrixXd p(n, 2);
  for (int j = 0; j < n; ++j) p.row(j) << j, 0.0;
  return p;
}

TEST(Timing, NoPenTimingFallsBackToIndex) {
  const TimingResult r = clean_timing(straight_line(5), Eigen::VectorXd());
  EXPECT_EQ(r.source, TimingSource::kIndex);
  EXPECT_TRUE(r.u.isApprox(Eigen::VectorXd::LinSpaced(5, 0.0, 1.0)));
}

}  // namespace
}  // namespace sts
