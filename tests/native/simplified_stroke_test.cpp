// Strokes the drawing tool simplified (issue 20, point 6). Blender 5.2 simplifies a stroke as it
// ends (301 pointer moves became 60 points): a straight run of the drawing is left as one long
// segment between short ones, and the samples it keeps keep their pen times. The same drawing,
// dense (as Blender 4.3 stores it) and simplified, must give the same motion: the joints on the
// stroke's stored points (its polyline) within 0.5% of the body's length in both (the simplified
// one was 1.0-2.7% below the straight run: the line's curve left each end of the long segment along
// its short neighbour's direction), and the same timing at the samples kept (the long steps of the
// simplified stroke are no bursts).
#include "spacetime_sketch/bake.hpp"
#include "spacetime_sketch/timing.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "test_util.hpp"

namespace sts {
namespace {

// A pen's drawing in screen pixels (y up) as 301 pointer moves 0.01 s apart, at whole pixels: a
// dive down a quarter circle (radius 200 px), a straight run along the ground (600 px), a rise up
// a quarter circle; the pen slower at the ends than in the middle.
struct Drawing {
  Eigen::MatrixXd px;          // N x 2
  Eigen::VectorXd delta_time;  // N
};

Drawing dense_drawing() {
  const double pi = std::numbers::pi, arc = 100.0 * pi, run = 600.0, total = 2.0 * arc + run;
  const auto at = [&](double a) -> Vec2 {  // the point at arc length a
    if (a < arc) return Vec2(200.0 + 200.0 * std::cos(pi + a / 200.0), 300.0 + 200.0 * std::sin(pi + a / 200.0));
    if (a < arc + run) return Vec2(200.0 + (a - arc), 100.0);
    const double th = -0.5 * pi + (a - arc - run) / 200.0;
    return Vec2(800.0 + 200.0 * std::cos(th), 300.0 + 200.0 * std::sin(th));
  };
  const int n = 301;
  Drawing d;
  d.px.resize(n, 2);
  d.delta_time.resize(n);
  for (int j = 0; j < n; ++j) {
    const double f = double(j) / (n - 1);
    const Vec2 p = at(total * (0.5 * f + 0.5 * f * f * (3.0 - 2.0 * f)));
    d.px.row(j) << std::round(p.x()), std::round(p.y());
    d.delta_time(j) = 0.01 * j;
  }
  return d;
}

// The samples Ramer-Douglas-Peucker keeps (the first and last always): every dropped sample lies
// within `tolerance` of the chord between the kept ones around it (Blender's adaptive simplify, in
// screen pixels).
void keep_farthest(const Eigen::MatrixXd& p, Eigen::Index a, Eigen::Index b, double tolerance, std::vector<bool>* keep) {
  if (b <= a + 1) return;
  const Vec2 from = p.row(a).transpose(), d = (p.row(b) - p.row(a)).transpose();
  double farthest = -1.0;
  Eigen::Index at = a;
  for (Eigen::Index j = a + 1; j < b; ++j) {
    const Vec2 q = p.row(j).transpose() - from;
    const double x = d.squaredNorm() > 0.0 ? std::clamp(q.dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    const double off = (q - x * d).norm();
    if (off > farthest) farthest = off, at = j;
  }
  if (farthest <= tolerance) return;
  (*keep)[static_cast<size_t>(at)] = true;
  keep_farthest(p, a, at, tolerance, keep);
  keep_farthest(p, at, b, tolerance, keep);
}

Drawing simplified(const Drawing& dense, double tolerance, std::vector<Eigen::Index>* kept) {
  const Eigen::Index n = dense.px.rows();
  std::vector<bool> keep(static_cast<size_t>(n), false);
  keep.front() = keep.back() = true;
  keep_farthest(dense.px, 0, n - 1, tolerance, &keep);
  kept->clear();
  for (Eigen::Index j = 0; j < n; ++j) {
    if (keep[static_cast<size_t>(j)]) kept->push_back(j);
  }
  Drawing out;
  out.px.resize(static_cast<Eigen::Index>(kept->size()), 2);
  out.delta_time.resize(static_cast<Eigen::Index>(kept->size()));
  for (size_t k = 0; k < kept->size(); ++k) {
    out.px.row(static_cast<Eigen::Index>(k)) = dense.px.row((*kept)[k]);
    out.delta_time(static_cast<Eigen::Index>(k)) = dense.delta_time((*kept)[k]);
  }
  return out;
}

double distance_to_polyline(const Points2& polyline, const Vec2& p) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index k = 0; k + 1 < polyline.rows(); ++k) {
    const Vec2 a = polyline.row(k).transpose(), d = (polyline.row(k + 1) - polyline.row(k)).transpose();
    const double x = d.squaredNorm() > 0.0 ? std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (p - a - x * d).norm());
  }
  return best;
}

// The drawing baked (path following, pen timing) on four bones 240 px long in all, seen from the
// right (orthographic: the view plane is the drawing's, in units of 100 px): the largest distance
// of a joint from the stored polyline over 120 frames, as a fraction of the body's length.
double joints_off_the_stroke(const Drawing& drawing) {
  const Eigen::Index n = drawing.px.rows();
  Points3 stroke_ws(n, 3);
  for (Eigen::Index j = 0; j < n; ++j) stroke_ws.row(j) << 0.0, drawing.px(j, 0) / 100.0, drawing.px(j, 1) / 100.0;
  Points3 joints(5, 3);
  for (int j = 0; j < 5; ++j) joints.row(j) << 0.0, 0.6 * j, 0.0;
  const int frames = 120;
  const Camera camera = test::look_at(Vec3(40.0, 5.0, 2.0), Vec3(0.0, 5.0, 2.0), Vec3::UnitZ(), true);
  const BakeInput in = test::curve_input(stroke_ws, drawing.delta_time, test::make_chain(joints, {0.0, 0.3, -0.2, 0.1}),
                                         std::vector<Camera>(frames, camera), BehaviorChoice::kPath);
  const BakeResult r = bake(in);
  Points2 stored(n, 2);
  for (Eigen::Index j = 0; j < n; ++j) stored.row(j) = camera.project_vp(stroke_ws.row(j).transpose()).transpose();
  const double body = 4 * 0.6;  // (orthographic, the bones in the view plane)
  double worst = 0.0;
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < 5; ++j) {
      const Vec2 q = camera.project_vp(r.joints_as.block<1, 3>(f, 3 * j).transpose());
      worst = std::max(worst, distance_to_polyline(stored, q));
    }
  }
  return worst / body;
}

class SimplifiedStroke : public ::testing::TestWithParam<double> {};
class SimplifiedStrokeTiming : public ::testing::TestWithParam<double> {};

TEST_P(SimplifiedStroke, JointsLieOnTheStoredPointsAsOnTheDenseDrawing) {
  const Drawing dense = dense_drawing();
  std::vector<Eigen::Index> kept;
  const Drawing sparse = simplified(dense, GetParam(), &kept);
  // The fixture: 5x fewer points or more (46 at 0.5 px, 26 at 1 px), the straight run one segment.
  ASSERT_LE(5 * sparse.px.rows(), dense.px.rows());
  double longest = 0.0;
  for (Eigen::Index k = 1; k < sparse.px.rows(); ++k) longest = std::max(longest, (sparse.px.row(k) - sparse.px.row(k - 1)).norm());
  ASSERT_GT(longest, 550.0);
  // Measured: dense 0.04%; simplified 0.23% at 0.5 px, 0.31% at 1 px (1.04% and 1.04% before).
  EXPECT_LT(joints_off_the_stroke(dense), 0.005);
  EXPECT_LT(joints_off_the_stroke(sparse), 0.005) << sparse.px.rows() << " points";
}

TEST_P(SimplifiedStrokeTiming, AtTheKeptSamplesItIsTheDenseDrawings) {
  // The simplified stroke's steps are long where its segments are (the pen's speed): no bursts.
  const Drawing dense = dense_drawing();
  std::vector<Eigen::Index> kept;
  const Drawing sparse = simplified(dense, GetParam(), &kept);
  const TimingResult all = clean_timing(dense.px, dense.delta_time), few = clean_timing(sparse.px, sparse.delta_time);
  EXPECT_EQ(few.source, TimingSource::kPen) << few.note;
  EXPECT_EQ(few.note.find("burst"), std::string::npos) << few.note;
  EXPECT_NEAR(few.duration, all.duration, 1e-9);
  double worst = 0.0;
  for (size_t k = 0; k < kept.size(); ++k) worst = std::max(worst, std::abs(few.u(static_cast<Eigen::Index>(k)) - all.u(kept[k])));
  EXPECT_LT(worst, 0.02);  // measured: 0.002, 0.006, 0.016
}

std::string tolerance_name(const ::testing::TestParamInfo<double>& info) {
  return "Px" + std::to_string(static_cast<int>(10.0 * info.param));
}

// (At 2 px, 17 points, the curve through the samples keeps to the drawn arcs, which lie up to 2 px
// off the chords: 0.7% of the body.)
INSTANTIATE_TEST_SUITE_P(Tolerances, SimplifiedStroke, ::testing::Values(0.5, 1.0), tolerance_name);
INSTANTIATE_TEST_SUITE_P(Tolerances, SimplifiedStrokeTiming, ::testing::Values(0.5, 1.0, 2.0), tolerance_name);

}  // namespace
}  // namespace sts
