// Wave curves (paper Sec. 5.2; dloa.hpp: WaveDloa; bake.hpp: WaveLayer). What is checked comes from
// the wave stroke alone: on a straight base the line's angles are the base's plus the angles of the
// wave's chords over the window at that phase; the shape travels (joint i at t is joint i + 1 a
// window step later); the motion is periodic with the set cycles; the same wave gives the same
// offsets on a bent base; amplitude and influence scale it; two waves add; through a bake the
// targets follow; a wave shorter than the body is refused.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "test_util.hpp"

namespace sts {
namespace {

constexpr double kPi = std::numbers::pi;

// A sine wave along +x in the view plane: `periods` whole periods over `length`, amplitude `height`.
Points2 sine_wave(double length = 8.0, double height = 0.6, int periods = 2, int n = 801) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) {
    const double x = length * j / (n - 1);
    p.row(j) << x, height * std::sin(2.0 * kPi * periods * x / length);
  }
  return p;
}

// A still line: one key line (the straight or bent line the wave rides on).
DloaPtr still(const Points2& line) { return std::make_shared<const KeyframedDloa>(std::vector<KeyLine>{{0.0, line}}); }

Points2 straight_line(double length = 2.0, double angle = 0.3, int n = 5) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) p.row(j) = (double(j) / (n - 1)) * length * Vec2(std::cos(angle), std::sin(angle));
  return p;
}

Points2 bent_line(int n = 5) {
  Points2 p(n, 2);
  for (int j = 0; j < n; ++j) {
    const double a = 0.7 * j / (n - 1);
    p.row(j) << 0.5 * j * std::cos(a), 0.5 * j * std::sin(a);
  }
  return p;
}

Eigen::VectorXd uniform(int joints = 5) { return Eigen::VectorXd::LinSpaced(joints, 0.0, 1.0); }

// The wave's point at arc-length fraction u, extended periodically by its end-to-end vector
// (computed here from the polyline itself, independently of WaveDloa).
Vec2 wave_at(const Points2& wave, double u) {
  std::vector<double> arc{0.0};
  for (Eigen::Index j = 1; j < wave.rows(); ++j) arc.push_back(arc.back() + (wave.row(j) - wave.row(j - 1)).norm());
  const double turns = std::floor(u);
  const double a = (u - turns) * arc.back();
  size_t j = 1;
  while (j + 1 < arc.size() && arc[j] < a) ++j;
  const double f = (a - arc[j - 1]) / (arc[j] - arc[j - 1]);
  const Vec2 end_to_end = (wave.row(wave.rows() - 1) - wave.row(0)).transpose();
  const auto row = static_cast<Eigen::Index>(j);
  return ((1.0 - f) * wave.row(row - 1) + f * wave.row(row)).transpose() + turns * end_to_end;
}

// The angles the wave adds to segment k at time t: its chord over the window, against x_ref.
Eigen::VectorXd expected_offsets(const Points2& wave, double window, double cycles, double sign, double t,
                                 const Eigen::VectorXd& s) {
  const Vec2 x = (wave.row(wave.rows() - 1) - wave.row(0)).transpose().normalized();
  Eigen::VectorXd out(s.size() - 1);
  for (Eigen::Index k = 0; k + 1 < s.size(); ++k) {
    const Vec2 chord = wave_at(wave, window * s(k + 1) + sign * cycles * t) - wave_at(wave, window * s(k) + sign * cycles * t);
    out(k) = std::atan2(x.x() * chord.y() - x.y() * chord.x(), x.dot(chord));
  }
  return out;
}

WaveDloa::Options options(double cycles = 1.0, WaveDloa::Travel travel = WaveDloa::Travel::kHeadToTail) {
  WaveDloa::Options o;
  o.cycles = cycles;
  o.travel = travel;
  return o;
}

TEST(Wave, OnAStraightLineTheAnglesAreTheLinesPlusTheWindowsChords) {
  const Points2 base_line = straight_line();
  const DloaPtr base = still(base_line);
  const Points2 wave = sine_wave();
  const double window = 0.25;  // (a body 2 long on a wave 8 long)
  const WaveDloa dloa(base, wave, window, options(2.0));
  const Eigen::VectorXd s = uniform();
  for (double t : {0.0, 0.1, 0.37, 0.5, 0.93, 1.0}) {
    const PolarLine got = dloa.at(t, s), under = base->at(t, s);
    const Eigen::VectorXd want = expected_offsets(wave, window, 2.0, -1.0, t, s);
    for (Eigen::Index k = 0; k < want.size(); ++k) {
      EXPECT_NEAR(got.angle(k), under.angle(k) + want(k), 1e-9) << t << " " << k;
      EXPECT_NEAR(got.length(k), under.length(k), 1e-12);  // lengths and root stay the line's
    }
    EXPECT_TRUE(test::near_vec(got.root, under.root, 1e-12));
    EXPECT_GT(want.cwiseAbs().maxCoeff(), 0.1) << t;  // (the wave really bends it)
  }
}

TEST(Wave, TheShapeTravelsFromHeadToTailOrBack) {
  const Points2 wave = sine_wave();
  const double window = 0.25, cycles = 1.5;
  const Eigen::VectorXd s = uniform(9);
  const double ds = s(1) - s(0);
  const double step = window * ds / cycles;  // the time the window takes to move one segment along the wave
  for (auto travel : {WaveDloa::Travel::kHeadToTail, WaveDloa::Travel::kTailToHead}) {
    const WaveDloa dloa(still(straight_line(2.0, 0.0, 9)), wave, window, options(cycles, travel));
    for (double t : {0.05, 0.3, 0.61}) {
      const Eigen::VectorXd now = dloa.offsets(t, s), later = dloa.offsets(t + step, s);
      for (Eigen::Index k = 0; k + 1 < now.size(); ++k) {
        if (travel == WaveDloa::Travel::kHeadToTail) {
          EXPECT_NEAR(later(k + 1), now(k), 1e-9) << t << " " << k;  // what segment k showed moves to k + 1
        } else {
          EXPECT_NEAR(later(k), now(k + 1), 1e-9) << t << " " << k;  // ... moves to k - 1
        }
      }
    }
  }
}

TEST(Wave, TheMotionIsPeriodicWithItsCycles) {
  const double cycles = 3.0;
  const WaveDloa dloa(still(bent_line()), sine_wave(8.0, 0.6, 3), 0.25, options(cycles));
  const Eigen::VectorXd s = uniform();
  for (double t : {0.0, 0.12, 0.4}) {
    const PolarLine a = dloa.at(t, s), b = dloa.at(t + 1.0 / cycles, s), c = dloa.at(t + 2.0 / cycles, s);
    for (Eigen::Index k = 0; k < a.segments(); ++k) {
      EXPECT_NEAR(a.angle(k), b.angle(k), 1e-9);
      EXPECT_NEAR(a.angle(k), c.angle(k), 1e-9);
    }
  }
  // ...and continuous over the seam of the periodic extension (no jump as the window wraps).
  double worst = 0.0;
  for (int f = 0; f < 4000; ++f) {
    const Eigen::VectorXd a = dloa.offsets(f / 4000.0, s), b = dloa.offsets((f + 1) / 4000.0, s);
    worst = std::max(worst, (a - b).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 0.03);  // (the steepest change of the wave itself is about 0.02 per step)
}

TEST(Wave, TheSameWaveGivesTheSameOffsetsOnABentLine) {
  const Points2 wave = sine_wave();
  const WaveDloa on_straight(still(straight_line()), wave, 0.25, options(2.0));
  const WaveDloa on_bent(still(bent_line()), wave, 0.25, options(2.0));
  const DloaPtr straight = still(straight_line()), bent = still(bent_line());
  const Eigen::VectorXd s = uniform();
  for (double t : {0.0, 0.3, 0.8}) {
    const Eigen::VectorXd a = on_straight.at(t, s).angle - straight->at(t, s).angle;
    const Eigen::VectorXd b = on_bent.at(t, s).angle - bent->at(t, s).angle;
    EXPECT_TRUE(a.isApprox(b, 1e-12)) << t;
  }
}

TEST(Wave, AmplitudeAndInfluenceScaleItAndTwoWavesAdd) {
  const Points2 wave = sine_wave();
  const DloaPtr base = still(straight_line());
  const Eigen::VectorXd s = uniform();
  WaveDloa::Options half = options(2.0);
  half.amplitude = 0.5;
  half.influence = Influence{0.2, 0.4, 0.9, 0.3};  // in from 0.2 to 0.4, held to 0.7, out by 0.9
  const WaveDloa full(base, wave, 0.25, options(2.0));
  const auto scaled = std::make_shared<const WaveDloa>(base, wave, 0.25, half);
  for (double t : {0.1, 0.3, 0.5, 0.8, 0.95}) {
    const Eigen::VectorXd d_full = full.at(t, s).angle - base->at(t, s).angle;
    const Eigen::VectorXd d_half = scaled->at(t, s).angle - base->at(t, s).angle;
    const double w = 0.5 * half.influence.weight(t);
    EXPECT_TRUE(d_half.isApprox(w * d_full, 1e-12) || (w == 0.0 && d_half.isZero(0.0))) << t;
  }
  EXPECT_EQ(half.influence.weight(0.1), 0.0);
  EXPECT_EQ(half.influence.weight(0.5), 1.0);
  // A second wave on top of the first adds its offsets.
  const Points2 other = sine_wave(6.0, 0.3, 1);
  const WaveDloa both(scaled, other, 2.0 / 6.0, options(1.0, WaveDloa::Travel::kTailToHead));
  const WaveDloa alone(base, other, 2.0 / 6.0, options(1.0, WaveDloa::Travel::kTailToHead));
  for (double t : {0.3, 0.6}) {
    const Eigen::VectorXd sum = (scaled->at(t, s).angle - base->at(t, s).angle) + (alone.at(t, s).angle - base->at(t, s).angle);
    EXPECT_TRUE((both.at(t, s).angle - base->at(t, s).angle).isApprox(sum, 1e-12)) << t;
  }
}

TEST(Wave, BadWavesAreRefused) {
  const DloaPtr base = still(straight_line());
  EXPECT_THROW(WaveDloa(base, sine_wave(), 1.5, options()), std::invalid_argument);  // shorter than the body
  EXPECT_THROW(WaveDloa(base, Points2::Zero(1, 2), 0.5, options()), std::invalid_argument);
  Points2 closed(3, 2);
  closed << 0, 0, 1, 1, 0, 0;
  EXPECT_THROW(WaveDloa(base, closed, 0.5, options()), std::invalid_argument);  // no reference axis
}

// --- Through a bake: a wave layer over key lines ------------------------------------------------

// Blender's Right view: the camera on +X looking down -X; the view plane is (y, z).
Camera right_view() { return test::look_at(Vec3(20.0, 0.0, 0.0), Vec3::Zero(), Vec3::UnitZ(), true); }

ChainRest four_bones() {
  Points3 joints(5, 3);
  joints << 0, 0, 0, 0, 0.5, 0, 0, 1.0, 0, 0, 1.5, 0, 0, 2.0, 0;
  return test::make_chain(joints, {0.0, 0.0, 0.0, 0.0});
}

Points3 in_plane(const Points2& p, Vec2 offset = Vec2::Zero()) {  // view-plane (y, z) points at x = 0
  Points3 out(p.rows(), 3);
  for (Eigen::Index j = 0; j < p.rows(); ++j) out.row(j) << 0.0, p(j, 0) + offset.x(), p(j, 1) + offset.y();
  return out;
}

BakeInput straight_motion(int frames) {
  BakeInput in;
  in.rig.chain = four_bones();
  in.rig.cameras.assign(static_cast<size_t>(frames), right_view());
  KeyLinesBase keys;
  keys.keys.push_back({0.0, in_plane(straight_line(2.0, 0.0)), right_view()});
  in.base = keys;
  return in;
}

TEST(Wave, ABakedWaveLayerPutsTheJointsOnTheWavingLine) {
  constexpr int kFrames = 41;
  BakeInput in = straight_motion(kFrames);
  WaveLayer wave;
  wave.points_ws = in_plane(sine_wave(), Vec2(0.0, 3.0));  // drawn anywhere: only its shape matters
  wave.camera = right_view();
  wave.cycles = 2.0;
  in.layers.push_back(wave);
  const BakeResult r = bake(in);
  const Eigen::VectorXd s = in.rig.chain.joint_parameters();
  double wave_length = 0.0;  // (its arc length: the window is the body's 2 over it)
  const Points2 drawn = sine_wave();
  for (Eigen::Index j = 1; j < drawn.rows(); ++j) wave_length += (drawn.row(j) - drawn.row(j - 1)).norm();
  for (Eigen::Index f = 0; f < kFrames; f += 5) {
    const double t = double(f) / (kFrames - 1);
    const Eigen::VectorXd want = expected_offsets(drawn, 2.0 / wave_length, 2.0, -1.0, t, s);
    for (Eigen::Index k = 0; k + 1 < s.size(); ++k) {
      const Vec2 a = r.targets_vp.block<1, 2>(f, 2 * k).transpose(), b = r.targets_vp.block<1, 2>(f, 2 * k + 2).transpose();
      const Vec2 ja = right_view().project_vp(r.joints_as.block<1, 3>(f, 3 * k).transpose());
      const Vec2 jb = right_view().project_vp(r.joints_as.block<1, 3>(f, 3 * k + 3).transpose());
      EXPECT_NEAR(std::atan2((b - a).y(), (b - a).x()), want(k), 1e-9) << f << " " << k;  // (the base lies along +y: 0)
      EXPECT_NEAR(std::atan2((jb - ja).y(), (jb - ja).x()), want(k), 1e-6) << f << " " << k;
    }
  }
}

TEST(Wave, AWaveShorterThanTheBodyIsRefusedNamingItsLayer) {
  BakeInput in = straight_motion(5);
  WaveLayer wave;
  wave.points_ws = in_plane(sine_wave(1.5, 0.2, 1));
  wave.camera = right_view();
  in.layers.push_back(wave);
  try {
    Bake b(in);
    FAIL() << "a wave shorter than the body was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("the wave of layer 1 is shorter than the body"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace sts
