// Twist with the two cans (paper Sec. 5.3, Fig. 11; bake.hpp: TwistLayer, twist_at). The twist's
// interpolation (through the cans, held beyond them, linear between two, no wrap through 0), and
// a bake's rolls: the joints exactly where the match put them, each bone's pose its untwisted pose
// times a turn about its own y axis by the twist at its middle, on a space-time curve (the chain
// travels and stretches) and on a chain whose common ancestor is in the middle.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "test_util.hpp"

namespace sts {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(Twist, InterpolatesThroughTheCansAlongTheLineAndOverTime) {
  const std::vector<TwistCan> one{{0.5, 0.3, 0.7}};
  for (double s : {0.0, 0.4, 1.0}) {
    for (double t : {0.0, 0.3, 1.0}) EXPECT_DOUBLE_EQ(twist_at(one, s, t), 0.7);  // one can: everywhere
  }
  // The two cans: at one time along the line (linear between two), at two times over time.
  const std::vector<TwistCan> two{{0.2, 0.5, 0.0}, {0.8, 0.5, 1.2}};
  EXPECT_DOUBLE_EQ(twist_at(two, 0.2, 0.0), 0.0);
  EXPECT_NEAR(twist_at(two, 0.5, 0.9), 0.6, 1e-12);
  EXPECT_DOUBLE_EQ(twist_at(two, 1.0, 0.5), 1.2);  // held beyond the last can
  const std::vector<TwistCan> timed{{0.5, 0.0, 0.0}, {0.5, 0.5, 1.0}, {0.5, 1.0, 0.0}};
  EXPECT_DOUBLE_EQ(twist_at(timed, 0.3, 0.5), 1.0);
  EXPECT_GT(twist_at(timed, 0.3, 0.25), 0.3);
  EXPECT_LT(twist_at(timed, 0.3, 0.25), 0.8);
  // No wrap: from 170 to 190 degrees through 180.
  const std::vector<TwistCan> round{{0.0, 0.0, 170.0 * kPi / 180.0}, {0.0, 1.0, 190.0 * kPi / 180.0}};
  EXPECT_NEAR(twist_at(round, 0.0, 0.5), kPi, 1e-12);
  EXPECT_THROW(twist_at({}, 0.0, 0.0), std::invalid_argument);
}

Camera right_view() { return test::look_at(Vec3(20.0, 0.0, 0.0), Vec3::Zero(), Vec3::UnitZ(), true); }

ChainRest four_bones(int common = 0) {
  Points3 joints(5, 3);
  joints << 0, 0, 0, 0, 0.5, 0.1, 0, 1.1, 0.05, 0, 1.5, 0, 0, 2.0, 0.1;
  ChainRest chain = test::make_chain(joints, {0.0, 0.3, -0.2, 0.5});
  chain.common = common;
  return chain;
}

Points3 arc(int n = 60) {
  Points3 p(n, 3);
  for (int j = 0; j < n; ++j) {
    const double y = -6.0 + 12.0 * j / (n - 1);
    p.row(j) << 0.0, y, 2.0 * (1.0 - y * y / 36.0);
  }
  return p;
}

void expect_rolled(const BakeInput& plain, const BakeInput& twisted, const std::vector<TwistCan>& cans) {
  const BakeResult a = bake(plain), b = bake(twisted);
  const ChainSolver solver(plain.rig.chain);
  const int n = plain.rig.chain.bone_count();
  // Each bone's middle: its rest head and tail among the line's joints.
  const Points3 rest = plain.rig.chain.joints_as();
  const Eigen::VectorXd s = plain.rig.chain.joint_parameters();
  // (and its direction along the line: a bone running against it, before the common ancestor,
  // rolls by minus the twist about its own axis, so that every bone turns the same way about the line)
  std::vector<double> middle(static_cast<size_t>(n)), along(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const Mat4& m = plain.rig.chain.rest_as[static_cast<size_t>(i)];
    const Vec3 head = m.topRightCorner<3, 1>();
    const Vec3 tail = (m * Eigen::Vector4d(0, plain.rig.chain.length[static_cast<size_t>(i)], 0, 1)).head<3>();
    Eigen::Index h = 0, t = 0;
    (rest.rowwise() - head.transpose()).rowwise().squaredNorm().minCoeff(&h);
    (rest.rowwise() - tail.transpose()).rowwise().squaredNorm().minCoeff(&t);
    middle[static_cast<size_t>(i)] = 0.5 * (s(h) + s(t));
    along[static_cast<size_t>(i)] = s(t) >= s(h) ? 1.0 : -1.0;
  }
  double turned = 0.0;
  for (Eigen::Index f = 0; f < a.channels.rows(); ++f) {
    std::vector<ChainSolver::BonePose> pa, pb;
    Points3 ja, jb;
    solver.forward_kinematics(a.channels.row(f).data(), &pa, &ja);
    solver.forward_kinematics(b.channels.row(f).data(), &pb, &jb);
    EXPECT_LT((ja - jb).cwiseAbs().maxCoeff(), 1e-9) << f;  // the joints stay where the match put them
    const double t = double(f) / double(a.channels.rows() - 1);
    for (int i = 0; i < n; ++i) {
      const double r = along[static_cast<size_t>(i)] * twist_at(cans, middle[static_cast<size_t>(i)], t);
      const Mat3 want = pa[static_cast<size_t>(i)].lin * Eigen::AngleAxisd(r, Vec3::UnitY()).toRotationMatrix();
      EXPECT_LT((pb[static_cast<size_t>(i)].lin - want).cwiseAbs().maxCoeff(), 1e-9) << f << " " << i;
      EXPECT_LT((pb[static_cast<size_t>(i)].t - pa[static_cast<size_t>(i)].t).norm(), 1e-9);
      turned = std::max(turned, std::abs(r));
    }
  }
  EXPECT_GT(turned, 0.5);  // (it really twisted)
}

TEST(Twist, ABakedTwistRollsEachBoneAboutItsAxisAndKeepsTheJoints) {
  BakeInput plain = test::curve_input(arc(), Eigen::VectorXd(), four_bones(), std::vector<Camera>(21, right_view()),
                                      BehaviorChoice::kPath);
  BakeInput twisted = plain;
  const std::vector<TwistCan> cans{{0.0, 0.0, 0.0}, {1.0, 0.0, 0.4}, {0.0, 1.0, -0.3}, {1.0, 1.0, 1.4}};
  twisted.layers.push_back(TwistLayer{cans});
  expect_rolled(plain, twisted, cans);
}

TEST(Twist, OnALineThroughItsCommonAncestorTheBonesBeforeItRollToo) {
  BakeInput plain = test::curve_input(arc(), Eigen::VectorXd(), four_bones(2), std::vector<Camera>(11, right_view()),
                                      BehaviorChoice::kPath);
  BakeInput twisted = plain;
  const std::vector<TwistCan> cans{{0.1, 0.5, 0.9}, {0.9, 0.5, -0.6}};
  twisted.layers.push_back(TwistLayer{cans});
  expect_rolled(plain, twisted, cans);
}

// A can placed at a point of the space-time curve (issue 13, point 2): its time is when the body's
// middle passes that point, as path following times it.
TEST(Twist, ACanAtAPointOfTheCurveTakesTheTimeTheBodyPassesIt) {
  Points3 straight(41, 3);
  for (int j = 0; j < 41; ++j) straight.row(j) << 0.0, -10.0 + 0.5 * j, 0.0;  // even speed: u is arc length
  BakeInput in = test::curve_input(straight, Eigen::VectorXd(), four_bones(), std::vector<Camera>(11, right_view()),
                                   BehaviorChoice::kPath);
  std::get<CurveBase>(in.base).timing = TimingChoice::kArcLength;
  const Bake prepared(in);
  const double b = bake(in).body_ratio;
  std::vector<Vec2> middles;
  for (double at : {0.2, 0.5, 0.8}) {
    const double t = prepared.time_at_curve_point(at);
    EXPECT_NEAR(t, std::clamp((at - 0.5 * b) / (1.0 - b), 0.0, 1.0), 1e-9) << at;
    const Points2 line = prepared.line_at(t, (Eigen::VectorXd(3) << 0.0, 0.5, 1.0).finished());
    middles.push_back(line.row(1).transpose());
  }
  // (at those times the body's middle is at those points of the 20-unit stroke: 6 units apart)
  EXPECT_NEAR((middles[1] - middles[0]).norm(), 6.0, 1e-6);
  EXPECT_NEAR((middles[2] - middles[1]).norm(), 6.0, 1e-6);
  EXPECT_THROW(prepared.time_at_curve_point(1.5), std::invalid_argument);
  BakeInput keyed = in;
  KeyLinesBase lines;
  lines.keys.push_back({0.0, straight.topRows(10), right_view()});
  keyed.base = lines;
  EXPECT_THROW(Bake(keyed).time_at_curve_point(0.5), std::invalid_argument);
}

TEST(Twist, TwoTwistLayersAddAndBadCansAreRefused) {
  BakeInput plain = test::curve_input(arc(), Eigen::VectorXd(), four_bones(), std::vector<Camera>(5, right_view()),
                                      BehaviorChoice::kPath);
  BakeInput both = plain, sum = plain;
  both.layers.push_back(TwistLayer{{{0.0, 0.0, 0.3}}});
  both.layers.push_back(TwistLayer{{{0.0, 0.0, 0.5}}});
  sum.layers.push_back(TwistLayer{{{0.0, 0.0, 0.8}}});
  EXPECT_LT((bake(both).channels - bake(sum).channels).cwiseAbs().maxCoeff(), 1e-12);
  for (const TwistCan& bad : {TwistCan{1.5, 0.0, 0.1}, TwistCan{0.5, -0.5, 0.1}, TwistCan{0.5, 0.5, NAN}}) {
    BakeInput in = plain;
    in.layers.push_back(TwistLayer{{bad}});
    EXPECT_THROW(Bake b(in), std::invalid_argument);
  }
  BakeInput twice = plain;
  twice.layers.push_back(TwistLayer{{{0.5, 0.5, 0.1}, {0.5, 0.5, 0.2}}});
  EXPECT_THROW(Bake b(twice), std::invalid_argument);
  BakeInput none = plain;
  none.layers.push_back(TwistLayer{});
  EXPECT_THROW(Bake b(none), std::invalid_argument);
}

}  // namespace
}  // namespace sts
