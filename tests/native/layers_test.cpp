// A motion's layers (bake.hpp: BakeInput::layers; dloa.hpp: BlendDloa, RelativeKeyDloa): over-sketched
// keys (paper Sec. 5.1), absolute and relative, on a space-time curve and on key lines. What is
// checked comes from the input alone: at a key's time the line is the key; outside its interval
// the motion is exactly the one without it; the blend is C1 at the interval's ends and at the key;
// a relative key keeps its difference from the line underneath when the base is redrawn; a key at
// a key line's time replaces that key line; times from the curve; stack order; errors.
#include "spacetime_sketch/bake.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "test_util.hpp"

namespace sts {
namespace {

using test::near_vec;

// Blender's Right view: the camera on +X looking down -X, screen right +Y, up +Z (orthographic:
// the view plane is (y, z)).
Camera right_view() { return test::look_at(Vec3(20.0, 0.0, 0.0), Vec3::Zero(), Vec3::UnitZ(), true); }

// Four connected bones along +Y, 2 units in all, at the origin.
ChainRest four_bones() {
  Points3 joints(5, 3);
  joints << 0, 0, 0, 0, 0.5, 0, 0, 1.0, 0, 0, 1.5, 0, 0, 2.0, 0;
  return test::make_chain(joints, {0.0, 0.0, 0.0, 0.0});
}

// A gentle arc 12 units long in the plane x = 0 (index timing: the body keeps a steady speed).
Points3 arc(int n = 60, double height = 2.0) {
  Points3 p(n, 3);
  for (int j = 0; j < n; ++j) {
    const double y = -6.0 + 12.0 * j / (n - 1);
    p.row(j) << 0.0, y, height * (1.0 - y * y / 36.0);
  }
  return p;
}

// A line in the plane x = 0 from `from` (y, z) bending up by `bend`, `points` samples.
Points3 drawn_line(const Vec2& from, const Vec2& to, double bend, int points = 9) {
  Points3 p(points, 3);
  for (int j = 0; j < points; ++j) {
    const double f = double(j) / (points - 1);
    const Vec2 q = (1.0 - f) * from + f * to;
    p.row(j) << 0.0, q.x(), q.y() + bend * std::sin(std::numbers::pi * f);
  }
  return p;
}

Points2 view_of(const Points3& p) {
  Points2 out(p.rows(), 2);
  for (Eigen::Index j = 0; j < p.rows(); ++j) out.row(j) = right_view().project_vp(p.row(j).transpose()).transpose();
  return out;
}

constexpr int kFrames = 41;  // t = f / 40

BakeInput curve_motion(const Points3& stroke = arc()) {
  BakeInput in = test::curve_input(stroke, Eigen::VectorXd(), four_bones(),
                                   std::vector<Camera>(kFrames, right_view()), BehaviorChoice::kPath);
  in.default_span = 0.25;
  return in;
}

SketchedKey key_at(double t, const Points3& points) {
  SketchedKey key;
  key.t = t;
  key.points_ws = points;
  key.camera = right_view();
  return key;
}

SketchLayer layer_of(std::vector<SketchedKey> keys) { return SketchLayer{std::move(keys)}; }

Eigen::VectorXd parameters(const BakeInput& in) { return in.rig.chain.joint_parameters(); }

double line_length(const Points2& p) {
  double l = 0.0;
  for (Eigen::Index j = 1; j < p.rows(); ++j) l += (p.row(j) - p.row(j - 1)).norm();
  return l;
}

// Where the key's points are at the joints: matched end to end by arc length (as key lines).
Points2 key_at_joints(const Points3& key, const Eigen::VectorXd& s) { return points_at_fractions(view_of(key), s); }

// The key, drawn over the body near the middle of the arc, bent upwards.
Points3 bent_key() { return drawn_line(Vec2(-1.2, 1.9), Vec2(0.9, 2.1), 0.6); }

TEST(SketchedKey, AtItsTimeTheBodyLiesOnTheKey) {
  BakeInput in = curve_motion();
  in.layers.push_back(layer_of({key_at(0.5, bent_key())}));
  const BakeResult r = bake(in);
  const Eigen::VectorXd s = parameters(in);
  const Points2 expected = key_at_joints(bent_key(), s);
  const Eigen::Index f = kFrames / 2;  // t = 0.5
  for (Eigen::Index j = 0; j < s.size(); ++j) {
    EXPECT_TRUE(near_vec(r.targets_vp.block<1, 2>(f, 2 * j).transpose(), expected.row(j).transpose(), 1e-12)) << j;
    // ... and the solved joint is on it (the camera sees the armature's joint there).
    const Vec2 seen = right_view().project_vp(r.joints_as.block<1, 3>(f, 3 * j).transpose());
    EXPECT_TRUE(near_vec(seen, expected.row(j).transpose(), 1e-9)) << j;
  }
  ASSERT_EQ(r.layer_keys.size(), 1u);
  EXPECT_DOUBLE_EQ(r.layer_keys[0][0].t, 0.5);
  EXPECT_FALSE(r.layer_keys[0][0].reversed);
}

TEST(SketchedKey, OutsideItsIntervalTheMotionIsTheOneWithoutIt) {
  BakeInput without = curve_motion();
  BakeInput with = curve_motion();
  SketchedKey key = key_at(0.5, bent_key());
  key.before = 0.2;
  key.after = 0.1;
  with.layers.push_back(layer_of({key}));
  const BakeResult a = bake(without), b = bake(with);
  EXPECT_DOUBLE_EQ(b.layer_keys[0][0].start, 0.3);
  EXPECT_DOUBLE_EQ(b.layer_keys[0][0].end, 0.6);
  int inside = 0;
  for (Eigen::Index f = 0; f < kFrames; ++f) {
    const double t = double(f) / (kFrames - 1);
    if (t <= 0.3 || t >= 0.6) {
      EXPECT_EQ(a.channels.row(f), b.channels.row(f)) << "frame " << f << " must be bit for bit the motion without the key";
    } else {
      ++inside;
      EXPECT_NE(a.channels.row(f), b.channels.row(f)) << "frame " << f;
    }
  }
  EXPECT_EQ(inside, 11);
}

// The line of action's points at time t (the whole stack).
Points2 line_at(const Bake& bake, const BakeInput& in, double t) { return bake.line_at(t, parameters(in)); }

// C1: no jump in the line's points, and one-sided slopes that agree to O(h) (a kink would leave a
// gap that does not shrink with h).
TEST(SketchedKey, TheBlendIsC1AtTheIntervalsEndsAndAtTheKey) {
  BakeInput in = curve_motion();
  SketchedKey key = key_at(0.5, bent_key());
  key.before = 0.2;
  key.after = 0.3;
  in.layers.push_back(layer_of({key}));
  const Bake bake(in);
  const double scale = line_length(line_at(bake, in, 0.5));
  for (const double t0 : {0.3, 0.5, 0.8}) {
    SCOPED_TRACE(::testing::Message() << "t = " << t0);
    // Position: no jump.
    const double tiny = 1e-9;
    EXPECT_LE((line_at(bake, in, t0 + tiny) - line_at(bake, in, t0 - tiny)).cwiseAbs().maxCoeff(), 1e-6 * scale);
    // Velocity: the one-sided slopes agree to O(h) (a kink would leave a gap of order 1).
    double previous_gap = 0.0;
    for (const double h : {1e-3, 1e-4}) {
      const Points2 right = (line_at(bake, in, t0 + h) - line_at(bake, in, t0)) / h;
      const Points2 left = (line_at(bake, in, t0) - line_at(bake, in, t0 - h)) / h;
      const double gap = (right - left).cwiseAbs().maxCoeff();
      EXPECT_LE(gap, 200.0 * h * scale) << "h = " << h;
      if (h < 1e-3) {
        EXPECT_LT(gap, 0.5 * previous_gap + 1e-9 * scale) << "the gap must shrink with h (no kink)";
      }
      previous_gap = gap;
    }
  }
}

TEST(SketchedKey, DefaultIntervalsReachTheNeighbouringKeysOrTheDefaultSpan) {
  BakeInput in = curve_motion();
  in.layers.push_back(layer_of({key_at(0.6, bent_key()), key_at(0.3, drawn_line(Vec2(-3.5, 1.0), Vec2(-1.6, 1.8), 0.4))}));
  const BakeResult r = bake(in);
  const ResolvedKey& late = r.layer_keys[0][0];
  const ResolvedKey& early = r.layer_keys[0][1];
  EXPECT_DOUBLE_EQ(early.start, 0.3 - 0.25);  // no key before it: the default span
  EXPECT_DOUBLE_EQ(early.end, 0.6);           // up to the next key
  EXPECT_DOUBLE_EQ(late.start, 0.3);
  EXPECT_DOUBLE_EQ(late.end, 0.6 + 0.25);
  // Both keys are drawn exactly at their frames (t = 0.3: frame 12; t = 0.6: frame 24).
  const Eigen::VectorXd s = parameters(in);
  const Points2 at_12 = Eigen::Map<const Points2>(r.targets_vp.row(12).data(), s.size(), 2);
  const Points2 at_24 = Eigen::Map<const Points2>(r.targets_vp.row(24).data(), s.size(), 2);
  EXPECT_TRUE(test::near_mat(at_12, key_at_joints(drawn_line(Vec2(-3.5, 1.0), Vec2(-1.6, 1.8), 0.4), s), 1e-12));
  EXPECT_TRUE(test::near_mat(at_24, key_at_joints(bent_key(), s), 1e-12));
}

TEST(SketchedKey, AKeyDrawnFromTheOtherEndIsMatchedTheOtherWayRound) {
  BakeInput in = curve_motion();
  const Points3 forward = bent_key();
  const Points3 backward = forward.colwise().reverse();
  in.layers.push_back(layer_of({key_at(0.5, backward)}));
  Bake bake(in);
  const Points2 line = line_at(bake, in, 0.5);
  const Points2 expected = key_at_joints(forward, parameters(in));
  EXPECT_TRUE(test::near_mat(line, expected, 1e-12));
  EXPECT_TRUE(bake.solve().layer_keys[0][0].reversed);
}

// The reference a relative key keeps: the line underneath at its time, sampled finely along s.
void keep_reference(const BakeInput& in, size_t layer, SketchedKey* key) {
  const Eigen::VectorXd grid = Eigen::VectorXd::LinSpaced(129, 0.0, 1.0);
  key->reference_s = grid;
  key->reference_vp = Bake(in).line_at(key->t, grid, layer);
}

TEST(SketchedKey, RelativeKeyIsDrawnAtItsTimeAndRidesOnARedrawnBase) {
  BakeInput in = curve_motion();
  SketchedKey key = key_at(0.5, bent_key());
  key.relative = true;
  keep_reference(in, 0, &key);
  in.layers.push_back(layer_of({key}));
  const Eigen::VectorXd s = parameters(in);
  {
    // Nothing redrawn: at its time the line is the key, up to the reference's resampling (129 samples).
    const Bake bake(in);
    const Points2 line = line_at(bake, in, 0.5);
    EXPECT_LE((line - key_at_joints(bent_key(), s)).rowwise().norm().maxCoeff(), 1e-4 * line_length(line));
  }
  // The base redrawn: a higher, steeper arc. The key keeps its difference from what lies underneath:
  // angles, length ratios and the root offset from the new base at its time are the key's from its
  // reference.
  BakeInput redrawn = in;
  test::curve_of(redrawn).stroke_ws = arc(60, 3.5);
  const Bake bake(redrawn);
  const PolarLine base = PolarLine::from_points(bake.line_at(0.5, s, 0));
  const PolarLine on_top = PolarLine::from_points(bake.line_at(0.5, s));
  PolarLine drawn = PolarLine::from_points(key_at_joints(bent_key(), s));
  const PolarLine reference = PolarLine::from_points(Polyline2(key.reference_vp, key.reference_s).at_increasing(s));
  drawn.unwrap_to(reference);
  EXPECT_TRUE(near_vec(on_top.angle - base.angle, drawn.angle - reference.angle, 1e-9));
  EXPECT_TRUE(near_vec(on_top.length.cwiseQuotient(base.length), drawn.length.cwiseQuotient(reference.length), 1e-9));
  EXPECT_TRUE(near_vec(on_top.root - base.root, drawn.root - reference.root, 1e-9));
  // Not the absolute key: it moved with the base.
  EXPECT_GT((bake.line_at(0.5, s) - key_at_joints(bent_key(), s)).cwiseAbs().maxCoeff(), 0.1);
  // An absolute key would have stayed where it was drawn.
  BakeInput absolute = redrawn;
  std::get<SketchLayer>(absolute.layers[0]).keys[0].relative = false;
  EXPECT_TRUE(test::near_mat(Bake(absolute).line_at(0.5, s), key_at_joints(bent_key(), s), 1e-12));
}

// What a relative key keeps is the line underneath it as the bake applies it: the layers below and
// the keys of its own layer before it in time (one still blending there), at its time as resolved
// (a time from the curve too). Kept at the joints' parameters (where the bake asks the line: in
// polar form a blend's points depend on the parameters asked together), the key is drawn there at
// its time exactly.
TEST(SketchedKey, TheLineUnderAKeyIsWhatItIsAppliedOn) {
  const Eigen::VectorXd grid = Eigen::VectorXd::LinSpaced(129, 0.0, 1.0);
  const Eigen::VectorXd s = parameters(curve_motion());
  // An absolute key at 0.3 whose interval reaches past 0.5, then a key at 0.5 on the same layer.
  SketchedKey early = key_at(0.3, drawn_line(Vec2(-3.5, 1.0), Vec2(-1.6, 1.8), 0.4));
  early.before = 0.2;
  early.after = 0.4;
  BakeInput in = curve_motion();
  in.layers.push_back(layer_of({early, key_at(0.5, bent_key())}));
  BakeInput only_early = curve_motion();
  only_early.layers.push_back(layer_of({early}));
  const Points2 under = Bake(in).line_under(0, 1, grid);
  EXPECT_TRUE(test::near_mat(under, Bake(only_early).line_at(0.5, grid), 0.0));
  EXPECT_GT((under - Bake(in).line_at(0.5, grid, 0)).cwiseAbs().maxCoeff(), 0.05) << "the early key shows there";
  // Kept by a relative key: at its time the line is the key.
  BakeInput relative = in;
  SketchedKey& late = std::get<SketchLayer>(relative.layers[0]).keys[1];
  late.relative = true;
  late.reference_s = s;
  late.reference_vp = Bake(in).line_under(0, 1, s);
  EXPECT_TRUE(test::near_mat(Bake(relative).line_at(0.5, s), key_at_joints(bent_key(), s), 1e-12));
  // (Kept on a grid instead and resampled at the joints, it would miss the key by the difference
  // the parameters asked make to the blend underneath.)
  late.reference_s = grid;
  late.reference_vp = under;
  const Points2 resampled = Bake(relative).line_at(0.5, s);
  EXPECT_GT((resampled - key_at_joints(bent_key(), s)).rowwise().norm().maxCoeff(), 1e-4 * line_length(resampled));

  // A key timed by the curve: the line underneath at the time the curve gives it.
  const double y = 2.5, z = 2.0 * (1.0 - y * y / 36.0);
  SketchedKey timed = key_at(0.0, drawn_line(Vec2(y - 0.8, z + 0.5), Vec2(y + 0.8, z - 0.5), 0.3));
  timed.time = SketchedKey::Time::kNearestOnCurve;
  BakeInput on_curve = curve_motion();
  on_curve.layers.push_back(layer_of({timed}));
  const double t = bake(on_curve).layer_keys[0][0].t;
  const Bake probe(on_curve);
  ASSERT_GT(t, 0.5);
  const Points2 at_t = probe.line_under(0, 0, grid);
  EXPECT_TRUE(test::near_mat(at_t, Bake(curve_motion()).line_at(t, grid), 0.0));
  SketchedKey& kept = std::get<SketchLayer>(on_curve.layers[0]).keys[0];
  kept.relative = true;
  kept.reference_s = s;
  kept.reference_vp = probe.line_under(0, 0, s);
  EXPECT_TRUE(test::near_mat(Bake(on_curve).line_at(t, s), key_at_joints(timed.points_ws, s), 1e-12));
  EXPECT_THROW(probe.line_under(0, 1, grid), std::invalid_argument);
  EXPECT_THROW(probe.line_under(1, 0, grid), std::invalid_argument);
}

TEST(SketchedKey, RelativeOffsetScalesWithItsWeight) {
  // Halfway into its interval, the relative key adds half its angles and root offset and the square
  // root of its length ratios (RelativeKeyDloa).
  const Points2 base_points = (Points2(5, 2) << 0, 0, 1, 0, 2, 0, 3, 0, 4, 0).finished();
  const Points2 key_points = (Points2(5, 2) << 0, 1, 1, 1.5, 2, 2, 3, 2.5, 4, 3).finished();  // tilted, same span
  auto line = std::make_shared<const KeyframedDloa>(std::vector<KeyLine>{{0.0, base_points}});
  const Eigen::VectorXd grid = Eigen::VectorXd::LinSpaced(5, 0.0, 1.0);
  const RelativeKeyDloa relative(line, key_points, base_points, grid, Influence{0.0, 1.0, 2.0});
  const PolarLine full = relative.at(1.0, grid);
  EXPECT_TRUE(near_vec(full.points().reshaped<Eigen::RowMajor>(), key_points.reshaped<Eigen::RowMajor>(), 1e-12));
  const double w = Influence{0.0, 1.0, 2.0}.weight(0.5);
  EXPECT_DOUBLE_EQ(w, 0.5);
  const PolarLine half = relative.at(0.5, grid);
  const double tilt = std::atan2(0.5, 1.0);
  EXPECT_TRUE(near_vec(half.angle, Eigen::VectorXd::Constant(4, 0.5 * tilt), 1e-12));
  EXPECT_TRUE(near_vec(half.length, Eigen::VectorXd::Constant(4, std::pow(std::hypot(1.0, 0.5), 0.5)), 1e-12));
  EXPECT_TRUE(near_vec(half.root, Vec2(0.0, 0.5), 1e-12));
  EXPECT_TRUE(near_vec(relative.at(2.5, grid).points().reshaped<Eigen::RowMajor>(),
                       base_points.reshaped<Eigen::RowMajor>(), 0.0));
}

// Key lines: a line on each of three keyframes, drawn over a body lying along +Y.
BakeInput keyed_motion() {
  BakeInput in;
  KeyLinesBase base;
  const Points3 lines[] = {drawn_line(Vec2(-4.0, 0.0), Vec2(-2.0, 0.0), 0.3), drawn_line(Vec2(-1.0, 1.0), Vec2(1.0, 1.0), 0.8),
                           drawn_line(Vec2(2.0, 0.0), Vec2(4.0, 0.5), -0.4)};
  const double times[] = {0.0, 0.5, 1.0};
  for (int k = 0; k < 3; ++k) base.keys.push_back({times[k], lines[k], right_view()});
  in.base = base;
  in.rig.chain = four_bones();
  in.rig.cameras.assign(kFrames, right_view());
  in.default_span = 0.25;
  return in;
}

TEST(SketchedKey, OnKeyLinesAKeyAtAKeyLinesTimeReplacesIt) {
  const Points3 redrawn = drawn_line(Vec2(-1.5, 0.5), Vec2(0.5, 1.5), -0.5);
  BakeInput over = keyed_motion();
  over.layers.push_back(layer_of({key_at(0.5, redrawn)}));
  BakeInput replaced = keyed_motion();
  std::get<KeyLinesBase>(replaced.base).keys[1].points_ws = redrawn;
  const BakeResult a = bake(over), b = bake(replaced);
  EXPECT_EQ(a.channels, b.channels) << "the same as key lines with that key redrawn, bit for bit";
  EXPECT_TRUE(a.layer_keys[0][0].replaces_key_line);
  // Muted (left out), the key lines are as drawn.
  EXPECT_NE(a.channels, bake(keyed_motion()).channels);
}

TEST(SketchedKey, OnKeyLinesAKeyBetweenKeyLinesBlendsBetweenItsNeighbours) {
  BakeInput in = keyed_motion();
  const Points3 inserted = drawn_line(Vec2(-2.5, 2.0), Vec2(-0.5, 2.5), 0.2);
  in.layers.push_back(layer_of({key_at(0.25, inserted)}));
  const BakeResult r = bake(in);
  const ResolvedKey& k = r.layer_keys[0][0];
  EXPECT_FALSE(k.replaces_key_line);
  EXPECT_DOUBLE_EQ(k.start, 0.0);
  EXPECT_DOUBLE_EQ(k.end, 0.5);
  const BakeResult plain = bake(keyed_motion());
  for (Eigen::Index f = 20; f < kFrames; ++f) EXPECT_EQ(r.channels.row(f), plain.channels.row(f)) << f;
  const Points2 at = Bake(in).line_at(0.25, parameters(in));
  EXPECT_TRUE(test::near_mat(at, key_at_joints(inserted, parameters(in)), 1e-12));
}

TEST(SketchedKey, TimeFromTheCurveIsWhenTheBodysMiddlePassesTheNearestPoint) {
  BakeInput in = curve_motion();
  const BakeResult plain = bake(in);
  // A short stroke drawn across the curve at y = 2.5 (the curve's u there is about 8.5 / 12).
  const double y = 2.5, z = 2.0 * (1.0 - y * y / 36.0);
  SketchedKey key = key_at(0.0, drawn_line(Vec2(y - 0.8, z + 0.5), Vec2(y + 0.8, z - 0.5), 0.0));
  key.time = SketchedKey::Time::kNearestOnCurve;
  in.layers.push_back(layer_of({key}));
  const BakeResult r = bake(in);
  // The line's sample nearest to the key is the crossing: find its u on the followed line.
  const Polyline2& line = plain.line_vp;
  Eigen::Index nearest = 0;
  for (Eigen::Index j = 0; j < line.size(); ++j) {
    if (std::abs(line.points()(j, 0) - y) < std::abs(line.points()(nearest, 0) - y)) nearest = j;
  }
  const double expected = time_at_parameter(line.parameters()(nearest), plain.body_ratio);
  EXPECT_NEAR(r.layer_keys[0][0].t, expected, 2e-3);
  EXPECT_GT(r.layer_keys[0][0].t, 0.5);
}

TEST(SketchedKey, LayersApplyInStackOrder) {
  BakeInput in = curve_motion();
  const Points3 lower = bent_key(), upper = drawn_line(Vec2(-1.0, 2.5), Vec2(1.0, 1.5), -0.3);
  in.layers.push_back(layer_of({key_at(0.5, lower)}));
  in.layers.push_back(layer_of({key_at(0.5, upper)}));
  const Bake bake(in);
  const Eigen::VectorXd s = parameters(in);
  EXPECT_TRUE(test::near_mat(bake.line_at(0.5, s, 1), key_at_joints(lower, s), 1e-12));
  EXPECT_TRUE(test::near_mat(bake.line_at(0.5, s), key_at_joints(upper, s), 1e-12)) << "the upper layer wins";
  // Below both: the base.
  EXPECT_TRUE(test::near_mat(bake.line_at(0.5, s, 0), Bake(curve_motion()).line_at(0.5, s), 0.0));
}

TEST(SketchedKey, BadKeysAreRefused) {
  auto refused = [](BakeInput in, const std::string& words) {
    try {
      Bake b(std::move(in));
      ADD_FAILURE() << "accepted; expected an error with '" << words << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  BakeInput two = curve_motion();
  two.layers.push_back(layer_of({key_at(0.5, bent_key()), key_at(0.5, bent_key())}));
  refused(two, "at one time");
  BakeInput late = curve_motion();
  late.layers.push_back(layer_of({key_at(1.2, bent_key())}));
  refused(late, "outside the motion's range");
  BakeInput empty_interval = curve_motion();
  SketchedKey key = key_at(0.5, bent_key());
  key.before = 0.0;
  empty_interval.layers.push_back(layer_of({key}));
  refused(empty_interval, "does not hold its key");
  BakeInput curve_time = keyed_motion();
  SketchedKey timed = key_at(0.5, bent_key());
  timed.time = SketchedKey::Time::kNearestOnCurve;
  curve_time.layers.push_back(layer_of({timed}));
  refused(curve_time, "base is key lines");
  BakeInput no_reference = curve_motion();
  SketchedKey relative = key_at(0.5, bent_key());
  relative.relative = true;
  no_reference.layers.push_back(layer_of({relative}));
  refused(no_reference, "no reference line");
  BakeInput one_point = curve_motion();
  one_point.layers.push_back(layer_of({key_at(0.5, bent_key().topRows(1))}));
  refused(one_point, "at least 2 finite points");
}

}  // namespace
}  // namespace sts
