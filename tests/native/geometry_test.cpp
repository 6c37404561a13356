// Geometry (geometry.hpp): Camera projection, unprojection, rays and depth for perspective and
// orthographic cameras at seeded random rigid placements; Polyline2 evaluation and length;
// quaternion sign compatibility.
#include "spacetime_sketch/geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "test_util.hpp"

namespace sts {
namespace {

using test::near_vec;

Camera random_camera(std::mt19937& rng, bool orthographic) {
  Camera c;
  c.world_from_camera = test::random_rigid(rng, 8.0);
  c.orthographic = orthographic;
  return c;
}

// A world point at the given view-plane point and depth, built from the camera's axes directly
// (independent of unproject_ws).
Vec3 point_in_view(const Camera& c, const Vec2& vp, double depth) {
  const Mat3 r = c.world_from_camera.topLeftCorner<3, 3>();
  const Vec3 eye = c.world_from_camera.topRightCorner<3, 1>();
  const Vec3 cs = c.orthographic ? Vec3(vp.x(), vp.y(), -depth) : Vec3(vp.x() * depth, vp.y() * depth, -depth);
  return eye + r * cs;
}

class CameraKinds : public ::testing::TestWithParam<bool> {};

TEST_P(CameraKinds, ProjectUnprojectRoundTrip) {
  const bool ortho = GetParam();
  std::mt19937 rng(ortho ? 11 : 12);
  for (int trial = 0; trial < 200; ++trial) {
    const Camera c = random_camera(rng, ortho);
    const Vec2 vp(test::random_scalar(rng, -2.0, 2.0), test::random_scalar(rng, -2.0, 2.0));
    const double depth = test::random_scalar(rng, 0.1, 50.0);
    const Vec3 p = c.unproject_ws(vp, depth);
    EXPECT_TRUE(near_vec(p, point_in_view(c, vp, depth), 1e-11 * (1.0 + depth)));
    EXPECT_TRUE(near_vec(c.project_vp(p), vp, 1e-12 * (1.0 + depth)));
    EXPECT_NEAR(c.depth(p), depth, 1e-12 * (1.0 + depth));
    // And from the world side: a point in front of the camera comes back from its projection and depth.
    const Vec3 q = point_in_view(c, Vec2(test::random_scalar(rng, -1.0, 1.0), test::random_scalar(rng, -1.0, 1.0)),
                                 test::random_scalar(rng, 0.5, 30.0));
    EXPECT_TRUE(near_vec(c.unproject_ws(c.project_vp(q), c.depth(q)), q, 1e-11 * (1.0 + q.norm())));
  }
}

TEST_P(CameraKinds, PointsAlongTheRayProjectToItsPoint) {
  const bool ortho = GetParam();
  std::mt19937 rng(ortho ? 21 : 22);
  for (int trial = 0; trial < 100; ++trial) {
    const Camera c = random_camera(rng, ortho);
    const Vec2 vp(test::random_scalar(rng, -1.5, 1.5), test::random_scalar(rng, -1.5, 1.5));
    Vec3 origin, dir;
    c.ray_ws(vp, &origin, &dir);
    EXPECT_NEAR(dir.norm(), 1.0, 1e-14);
    double previous_depth = -std::numeric_limits<double>::infinity();
    for (const double lambda : {0.3, 1.0, 4.0, 17.0, 60.0}) {
      const Vec3 p = origin + lambda * dir;
      EXPECT_TRUE(near_vec(c.project_vp(p), vp, 1e-11 * (1.0 + lambda)));
      const double d = c.depth(p);
      EXPECT_GT(d, previous_depth) << "depth grows along the ray";
      previous_depth = d;
    }
    // The point at depth d lies on the ray.
    const Vec3 on = c.unproject_ws(vp, 7.5);
    const Vec3 rel = on - origin;
    EXPECT_LT((rel - rel.dot(dir) * dir).norm(), 1e-11 * (1.0 + rel.norm()));
    if (ortho) {
      // Orthographic rays are parallel to the camera's -Z and start in its plane.
      EXPECT_TRUE(near_vec(dir, c.world_from_camera.topLeftCorner<3, 3>() * Vec3(0.0, 0.0, -1.0), 1e-14));
      EXPECT_NEAR(c.depth(origin), 0.0, 1e-12);
    } else {
      // Perspective rays start at the eye.
      EXPECT_TRUE(near_vec(origin, c.world_from_camera.topRightCorner<3, 1>(), 0.0));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Geometry, CameraKinds, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& info) {
                           return info.param ? std::string("Orthographic") : std::string("Perspective");
                         });

TEST(Camera, AnalyticProjectionAtTheOrigin) {
  Camera persp;
  EXPECT_TRUE(near_vec(persp.project_vp(Vec3(2.0, 4.0, -2.0)), Vec2(1.0, 2.0), 1e-15));
  EXPECT_TRUE(near_vec(persp.project_vp(Vec3(-3.0, 1.5, -6.0)), Vec2(-0.5, 0.25), 1e-15));
  EXPECT_DOUBLE_EQ(persp.depth(Vec3(2.0, 4.0, -2.0)), 2.0);
  Camera ortho;
  ortho.orthographic = true;
  EXPECT_TRUE(near_vec(ortho.project_vp(Vec3(2.0, 4.0, -2.0)), Vec2(2.0, 4.0), 1e-15));
  EXPECT_TRUE(near_vec(ortho.project_vp(Vec3(2.0, 4.0, -9.0)), Vec2(2.0, 4.0), 1e-15));
  EXPECT_DOUBLE_EQ(ortho.depth(Vec3(2.0, 4.0, -9.0)), 9.0);
}

TEST(Camera, DepthOfATranslatedAndTurnedCamera) {
  // Camera at (1, 2, 3) looking along world +X (its -Z): depth is the distance along +X.
  const Camera c = test::look_at(Vec3(1.0, 2.0, 3.0), Vec3(5.0, 2.0, 3.0), Vec3(0.0, 0.0, 1.0), false);
  EXPECT_NEAR(c.depth(Vec3(4.0, -7.0, 11.0)), 3.0, 1e-14);
  EXPECT_NEAR(c.depth(Vec3(0.0, 2.0, 3.0)), -1.0, 1e-14);  // behind: negative
  // Right is world -Y, up is +Z: a point 1 right and 2 up at depth 4 projects to (0.25, 0.5).
  EXPECT_TRUE(near_vec(c.project_vp(Vec3(5.0, 1.0, 5.0)), Vec2(0.25, 0.5), 1e-14));
}

TEST(Camera, PointBehindPerspectiveCameraThrows) {
  std::mt19937 rng(31);
  for (int trial = 0; trial < 20; ++trial) {
    const Camera c = random_camera(rng, false);
    const Vec3 eye = c.world_from_camera.topRightCorner<3, 1>();
    const Mat3 r = c.world_from_camera.topLeftCorner<3, 3>();
    EXPECT_THROW(c.project_vp(eye + r * Vec3(0.3, -0.2, 2.0)), std::invalid_argument);  // behind
    EXPECT_THROW(c.project_vp(eye + r * Vec3(0.3, -0.2, 0.0)), std::invalid_argument);  // in the camera's plane
    EXPECT_THROW(c.project_vp(eye), std::invalid_argument);
    EXPECT_NO_THROW(c.project_vp(eye + r * Vec3(0.3, -0.2, -0.01)));
    // An orthographic camera projects points behind it too.
    Camera o = c;
    o.orthographic = true;
    EXPECT_TRUE(near_vec(o.project_vp(eye + r * Vec3(0.3, -0.2, 2.0)), Vec2(0.3, -0.2), 1e-12));
  }
}

// ----- Polyline2 -------------------------------------------------------------------------------

Points2 pts(std::initializer_list<std::pair<double, double>> xy) {
  Points2 p(static_cast<Eigen::Index>(xy.size()), 2);
  Eigen::Index j = 0;
  for (const auto& [x, y] : xy) p.row(j++) << x, y;
  return p;
}

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  Eigen::Index j = 0;
  for (const double x : v) out(j++) = x;
  return out;
}

TEST(Polyline2, AtSampleParametersGivesTheSamples) {
  const Points2 p = pts({{0.0, 0.0}, {3.0, 0.0}, {3.0, 4.0}, {-1.0, 2.5}});
  const Eigen::VectorXd u = vec({0.0, 0.2, 0.7, 1.0});
  const Polyline2 line(p, u);
  EXPECT_EQ(line.size(), 4);
  for (Eigen::Index j = 0; j < 4; ++j) EXPECT_TRUE(near_vec(line.at(u(j)), p.row(j).transpose(), 1e-15)) << j;
}

TEST(Polyline2, LinearBetweenSamples) {
  const Points2 p = pts({{0.0, 0.0}, {3.0, 0.0}, {3.0, 4.0}, {-1.0, 2.5}});
  const Eigen::VectorXd u = vec({-1.0, 0.5, 2.0, 6.0});
  const Polyline2 line(p, u);
  for (Eigen::Index j = 0; j + 1 < 4; ++j) {
    for (const double f : {0.1, 0.25, 0.5, 0.9}) {
      const double uu = (1.0 - f) * u(j) + f * u(j + 1);
      const Vec2 expected = ((1.0 - f) * p.row(j) + f * p.row(j + 1)).transpose();
      EXPECT_TRUE(near_vec(line.at(uu), expected, 1e-14)) << "segment " << j << " f " << f;
    }
  }
}

TEST(Polyline2, ClampsOutsideItsRange) {
  const Points2 p = pts({{1.0, 2.0}, {3.0, 0.0}, {5.0, 5.0}});
  const Polyline2 line(p, vec({0.25, 0.5, 0.75}));
  EXPECT_TRUE(near_vec(line.at(0.0), Vec2(1.0, 2.0), 0.0));
  EXPECT_TRUE(near_vec(line.at(-100.0), Vec2(1.0, 2.0), 0.0));
  EXPECT_TRUE(near_vec(line.at(0.76), Vec2(5.0, 5.0), 0.0));
  EXPECT_TRUE(near_vec(line.at(1e9), Vec2(5.0, 5.0), 0.0));
}

TEST(Polyline2, RepeatedParameters) {
  // Two samples at u = 0.5: c is continuous from each side up to the jump between them.
  const Points2 p = pts({{0.0, 0.0}, {1.0, 0.0}, {1.0, 1.0}, {2.0, 1.0}});
  const Polyline2 line(p, vec({0.0, 0.5, 0.5, 1.0}));
  EXPECT_TRUE(near_vec(line.at(0.25), Vec2(0.5, 0.0), 1e-15));
  EXPECT_TRUE(near_vec(line.at(0.75), Vec2(1.5, 1.0), 1e-15));
  EXPECT_TRUE(near_vec(line.at(0.5 - 1e-12), Vec2(1.0, 0.0), 1e-10));
  EXPECT_TRUE(near_vec(line.at(0.5 + 1e-12), Vec2(1.0, 1.0), 1e-10));
  const Vec2 at = line.at(0.5);
  EXPECT_TRUE(at.allFinite());
  EXPECT_TRUE(at.isApprox(Vec2(1.0, 0.0)) || at.isApprox(Vec2(1.0, 1.0))) << at.transpose();

  // Repeated parameters at the ends, and three samples sharing one parameter.
  const Polyline2 ends(pts({{0.0, 0.0}, {1.0, 0.0}, {1.0, 2.0}, {1.0, 3.0}, {4.0, 3.0}, {5.0, 3.0}}),
                       vec({0.0, 0.0, 0.4, 0.4, 0.4, 1.0}));
  EXPECT_TRUE(near_vec(ends.at(0.2), Vec2(1.0, 1.0), 1e-15));
  EXPECT_TRUE(near_vec(ends.at(0.7), Vec2(4.5, 3.0), 1e-15));
  for (double uu = 0.0; uu <= 1.0; uu += 0.05) EXPECT_TRUE(ends.at(uu).allFinite()) << uu;
  const Polyline2 tail(pts({{0.0, 0.0}, {2.0, 0.0}, {2.0, 2.0}}), vec({0.0, 1.0, 1.0}));
  EXPECT_TRUE(near_vec(tail.at(0.5), Vec2(1.0, 0.0), 1e-15));
  EXPECT_TRUE(tail.at(1.0).allFinite());
}

TEST(Polyline2, NaNParameterThrows) {
  const Polyline2 line(pts({{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}}), vec({0.0, 0.5, 1.0}));
  EXPECT_THROW(line.at(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
}

TEST(Polyline2, Length) {
  EXPECT_DOUBLE_EQ(Polyline2(pts({{0.0, 0.0}, {3.0, 0.0}, {3.0, 4.0}}), vec({0.0, 0.5, 1.0})).length(), 7.0);
  EXPECT_DOUBLE_EQ(Polyline2(pts({{1.0, 1.0}, {4.0, 5.0}}), vec({0.0, 1.0})).length(), 5.0);
  // Back and forth counts twice; a repeated point adds nothing; parameters do not matter.
  EXPECT_DOUBLE_EQ(Polyline2(pts({{0.0, 0.0}, {2.0, 0.0}, {2.0, 0.0}, {0.0, 0.0}}), vec({0.0, 0.1, 0.1, 9.0})).length(),
                   4.0);
  // A regular polygon inscribed in the unit circle.
  const int n = 64;
  Points2 circle(n + 1, 2);
  for (int j = 0; j <= n; ++j)
    circle.row(j) << std::cos(2.0 * std::numbers::pi * j / n), std::sin(2.0 * std::numbers::pi * j / n);
  EXPECT_NEAR(Polyline2(circle, Eigen::VectorXd::LinSpaced(n + 1, 0.0, 1.0)).length(),
              2.0 * n * std::sin(std::numbers::pi / n), 1e-12);
}

TEST(Polyline2, InvalidInputThrows) {
  EXPECT_THROW(Polyline2(pts({{0.0, 0.0}}), vec({0.0})), std::invalid_argument);
  EXPECT_THROW(Polyline2(pts({{0.0, 0.0}, {1.0, 0.0}}), vec({0.0, 0.5, 1.0})), std::invalid_argument);
  EXPECT_THROW(Polyline2(pts({{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}}), vec({0.0, 0.6, 0.5})), std::invalid_argument);
  EXPECT_THROW(Polyline2(pts({{0.0, 0.0}, {1.0, 0.0}}), vec({0.5, 0.5})), std::invalid_argument);
  EXPECT_THROW(Polyline2(pts({{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}}), vec({0.0, std::nan(""), 1.0})),
               std::invalid_argument);
}

TEST(Quaternion, CompatiblePicksTheNearerSign) {
  std::mt19937 rng(41);
  for (int trial = 0; trial < 50; ++trial) {
    const Quat q = test::random_rotation(rng), ref = test::random_rotation(rng);
    const Quat c = compatible(q, ref);
    EXPECT_GE(c.dot(ref), 0.0);
    EXPECT_TRUE(c.toRotationMatrix().isApprox(q.toRotationMatrix(), 1e-12));  // the same rotation
    EXPECT_NEAR(std::abs(c.dot(q)), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace sts
