// Stroke features (features.hpp): cusps, loops and the choice of path / bounce / roll.
//
// The ground truth comes from the way each synthetic stroke is built (StrokeBuilder below): hops are
// parabolic arcs, so their contacts are where two arcs meet; loops are prolate trochoids, whose
// crossings are solved for in closed form. The catalogue test measures how often the automatic
// choice is right; the other tests check sampling invariance, jitter, the recorded pen strokes,
// random strokes and bad input.
#include "spacetime_sketch/features.hpp"

#include "spacetime_sketch/timing.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace sts {
namespace {

constexpr double kPi = std::numbers::pi;

// Recorded strokes (tests/data/strokes/*.json, read by test_util.hpp): the plane is (y, z).
// The recorded stroke with its parameter from the pen's timing, as the add-on makes it.
Polyline2 recorded_stroke(const std::string& name) {
  const test::RecordedStroke r = test::load_stroke(name);
  const Points2 points = r.position.rightCols<2>();
  return Polyline2(points, clean_timing(points, r.delta_time).u);
}

// ---------------------------------------------------------------------------------------------
// Checks every result must pass, whatever the stroke.

::testing::AssertionResult valid_features(const StrokeFeatures& f, const Polyline2& stroke,
                                          const FeatureOptions& options = {}) {
  const double u0 = stroke.parameters()(0), u1 = stroke.parameters()(stroke.size() - 1);
  auto fail = [](const std::string& why) { return ::testing::AssertionFailure() << why; };
  if (f.parts.empty()) return fail("no parts");
  if (f.parts.front().u_begin != u0) return fail("the first part does not begin at u_0");
  if (f.parts.back().u_end != u1) return fail("the last part does not end at u_{N-1}");
  size_t rolls = 0;
  for (size_t k = 0; k < f.parts.size(); ++k) {
    const Part& p = f.parts[k];
    if (!(p.u_begin < p.u_end)) return fail("empty part " + std::to_string(k));
    if (k > 0 && p.u_begin != f.parts[k - 1].u_end) return fail("parts not consecutive at " + std::to_string(k));
    if (p.behavior == Behavior::kRoll) {
      ++rolls;
      bool matches_a_loop = false;
      for (const Loop& l : f.loops) matches_a_loop |= l.u_enter == p.u_begin && l.u_exit == p.u_end;
      if (!matches_a_loop) return fail("roll part " + std::to_string(k) + " is not a loop's u_enter..u_exit");
    }
  }
  if (rolls > f.loops.size()) return fail("more roll parts than loops");
  for (size_t k = 0; k < f.cusps.size(); ++k) {
    const Cusp& c = f.cusps[k];
    if (!std::isfinite(c.u) || !c.point.allFinite() || !std::isfinite(c.turn)) return fail("non-finite cusp");
    if (c.u < u0 || c.u > u1) return fail("cusp outside the parameter range");
    if (c.sample < 0 || c.sample >= stroke.size()) return fail("cusp sample out of range");
    if (c.turn < options.min_cusp_turn || c.turn > kPi + 1e-12) return fail("cusp turn out of range");
    if (k > 0 && c.u < f.cusps[k - 1].u) return fail("cusps not ordered");
  }
  for (size_t k = 0; k < f.loops.size(); ++k) {
    const Loop& l = f.loops[k];
    if (!std::isfinite(l.u_enter) || !std::isfinite(l.u_exit) || !l.crossing.allFinite() || !std::isfinite(l.turning)) {
      return fail("non-finite loop");
    }
    if (l.u_enter < u0 || l.u_exit > u1 || l.u_exit < l.u_enter) return fail("loop parameters out of order");
    const double turns = l.turning / (2.0 * kPi);
    if (std::abs(turns - std::round(turns)) > 1e-9 || std::abs(turns) < 0.5) {
      return fail("loop turning is not a non-zero multiple of 2 pi: " + std::to_string(l.turning));
    }
    if (k > 0 && l.u_enter < f.loops[k - 1].u_exit) return fail("loops overlap");
  }
  return ::testing::AssertionSuccess();
}

// The stroke with seeded Gaussian jitter of sigma (absolute) added to every sample.
Polyline2 jittered(const Polyline2& stroke, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Points2 p = stroke.points();
  for (Eigen::Index j = 0; j < p.rows(); ++j) {
    const double dx = noise(rng), dy = noise(rng);  // in this order (argument order is unspecified)
    p.row(j) += Eigen::RowVector2d(dx, dy);
  }
  return Polyline2(p, stroke.parameters());
}

std::string describe(const StrokeFeatures& f) {
  std::ostringstream os;
  os << "cusps [";
  for (const Cusp& c : f.cusps) os << " u=" << c.u << " (" << c.turn * 180.0 / kPi << " deg)";
  os << " ] loops [";
  for (const Loop& l : f.loops) os << " " << l.u_enter << ".." << l.u_exit << " turning " << l.turning;
  os << " ] parts [";
  for (const Part& p : f.parts) os << " " << to_string(p.behavior) << " " << p.u_begin << ".." << p.u_end;
  os << " ]";
  return os.str();
}

// ---------------------------------------------------------------------------------------------
// Synthetic strokes with known features.

struct ExpectedLoop {
  double u_enter, u_exit;
  int sign;  // +1 counter-clockwise
};

struct Truth {
  std::vector<double> cusp_u;
  std::vector<ExpectedLoop> loops;
  std::vector<Part> parts;  // behaviours and boundaries
};

// A stroke made of pieces drawn one after the other, each a shape starting at the previous
// piece's end, with its own drawing time. The stroke's parameter u is drawing time over [0, 1],
// which is not proportional to arc length: a hop is drawn uniformly in its width (as a ball moves),
// a trochoid uniformly in its angle.
class StrokeBuilder {
 public:
  // A straight stroke by d.
  StrokeBuilder& line(Vec2 d, double duration = 1.0) {
    return add(
        Kind::kPath, [d](double t) { return Vec2(t * d); }, duration);
  }
  // A circular arc of the given radius turning through span (radians) to the left (turn +1) or
  // right (-1), starting along heading (radians from +x).
  StrokeBuilder& arc(double radius, double span, double heading, int turn, double duration = 1.0) {
    return add(
        Kind::kPath,
        [=](double t) {
          const double h = heading + turn * span * t;
          return Vec2(turn * radius * (std::sin(h) - std::sin(heading)),
                      turn * radius * (std::cos(heading) - std::cos(h)));
        },
        duration);
  }
  // Any smooth path piece, shape(0) = 0.
  StrokeBuilder& curve(std::function<Vec2(double)> shape, double duration = 1.0) {
    return add(Kind::kPath, std::move(shape), duration);
  }
  // A parabolic hop of the given width and height, towards +x (direction +1) or -x (-1).
  StrokeBuilder& hop(double width, double height, double direction = 1.0, double duration = 1.0) {
    return add(
        Kind::kHop, [=](double t) { return Vec2(direction * width * t, 4.0 * height * t * (1.0 - t)); }, duration);
  }
  // count loops of a prolate trochoid x = a q + r sin q, y = sign r (1 - cos q), q in [0, 2 pi count]
  // (r > a): it runs along +x and loops above it (sign +1, counter-clockwise) or below (sign -1);
  // all of it turned by heading.
  StrokeBuilder& loops(int count, double a, double r, int sign, double duration = 1.0, double heading = 0.0) {
    const double span = 2.0 * kPi * count;
    const Eigen::Rotation2Dd turn(heading);
    Piece& p = add(
                   Kind::kLoops,
                   [=](double t) {
                     const double q = span * t;
                     return Vec2(turn * Vec2(a * q + r * std::sin(q), sign * r * (1.0 - std::cos(q))));
                   },
                   duration)
                   .pieces_.back();
    // The crossings: by symmetry about q = pi (mod 2 pi), at pi -+ d with a d = r sin d.
    double lo = 1e-9, hi = kPi;
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      (a * mid < r * std::sin(mid) ? lo : hi) = mid;
    }
    const double d = 0.5 * (lo + hi);
    for (int m = 0; m < count; ++m) {
      const double base = 2.0 * kPi * m + kPi;
      p.loops_t.push_back({(base - d) / span, (base + d) / span});
    }
    p.sign = sign;
    return *this;
  }

  // The stroke's points at n parameters evenly spread in drawing time, placed by
  // x -> scale R(angle) x + offset.
  Polyline2 sample(Eigen::Index n, double angle = 0.0, double scale = 1.0, Vec2 offset = Vec2::Zero()) const {
    const Eigen::Rotation2Dd rot(angle);
    Points2 p(n, 2);
    Eigen::VectorXd u = Eigen::VectorXd::LinSpaced(n, 0.0, 1.0);
    for (Eigen::Index j = 0; j < n; ++j) p.row(j) = (scale * (rot * at(u(j))) + offset).transpose();
    return Polyline2(p, u);
  }

  // Arc length of the analytic stroke from u = 0 to u (a fine polyline).
  double arc_length(double u_end = 1.0) const {
    const int n = 20000;
    double len = 0.0;
    Vec2 prev = at(0.0);
    for (int k = 1; k <= n; ++k) {
      const Vec2 next = at(u_end * k / n);
      len += (next - prev).norm();
      prev = next;
    }
    return len;
  }

  // The features the stroke is built with: contacts where two hops meet, the trochoids' loops,
  // and the parts: a run of two or more hops bounces from its first take-off to its last landing
  // (a single hop has no contact: path), each loop rolls, the rest follows the path.
  Truth truth() const {
    Truth t;
    const std::vector<double> start = start_times();
    auto u_of = [&](size_t k, double local) { return (start[k] + local * pieces_[k].duration) / start.back(); };
    std::vector<Part> parts;
    auto push = [&](Behavior b, double u0, double u1) {
      if (!parts.empty() && parts.back().behavior == b && b != Behavior::kRoll) {
        parts.back().u_end = u1;
      } else {
        parts.push_back({b, u0, u1});
      }
    };
    for (size_t k = 0; k < pieces_.size(); ++k) {
      const Piece& p = pieces_[k];
      if (p.kind == Kind::kHop) {
        size_t last = k;
        while (last + 1 < pieces_.size() && pieces_[last + 1].kind == Kind::kHop) ++last;
        for (size_t m = k; m < last; ++m) t.cusp_u.push_back(u_of(m, 1.0));
        push(last > k ? Behavior::kBounce : Behavior::kPath, u_of(k, 0.0), u_of(last, 1.0));
        k = last;
      } else if (p.kind == Kind::kLoops) {
        double at_u = u_of(k, 0.0);
        for (const auto& [enter, exit] : p.loops_t) {
          t.loops.push_back({u_of(k, enter), u_of(k, exit), p.sign});
          push(Behavior::kPath, at_u, u_of(k, enter));
          push(Behavior::kRoll, u_of(k, enter), u_of(k, exit));
          at_u = u_of(k, exit);
        }
        push(Behavior::kPath, at_u, u_of(k, 1.0));
      } else {
        push(Behavior::kPath, u_of(k, 0.0), u_of(k, 1.0));
      }
    }
    t.parts = absorb_short_paths(parts);
    return t;
  }

  // The shortest expected path part next to a bounce that is kept, as a fraction of the length
  // (1 when there is none): catalogue strokes keep it well above min_part_length, so that their
  // truth does not hang on that threshold.
  double shortest_path_next_to_bounce() const {
    const std::vector<Part> parts = truth().parts;
    const double len = arc_length();
    double shortest = 1.0;
    for (size_t k = 0; k < parts.size(); ++k) {
      const bool next_to_bounce = (k > 0 && parts[k - 1].behavior == Behavior::kBounce) ||
                                  (k + 1 < parts.size() && parts[k + 1].behavior == Behavior::kBounce);
      if (parts[k].behavior == Behavior::kPath && next_to_bounce) {
        shortest = std::min(shortest, (arc_length(parts[k].u_end) - arc_length(parts[k].u_begin)) / len);
      }
    }
    return shortest;
  }

 private:
  enum class Kind { kPath, kHop, kLoops };

  // The documented rule: path parts shorter than min_part_length (5% of the length) next to a
  // bounce belong to it. Only hooks at a stroke's ends are that short in the catalogue.
  std::vector<Part> absorb_short_paths(std::vector<Part> parts) const {
    const double len = arc_length();
    const double min_length = FeatureOptions{}.min_part_length * len;
    std::vector<Part> out;
    for (size_t k = 0; k < parts.size(); ++k) {
      Part p = parts[k];
      const bool next_to_bounce = (!out.empty() && out.back().behavior == Behavior::kBounce) ||
                                  (k + 1 < parts.size() && parts[k + 1].behavior == Behavior::kBounce);
      if (p.behavior == Behavior::kPath && next_to_bounce && arc_length(p.u_end) - arc_length(p.u_begin) < min_length) {
        p.behavior = Behavior::kBounce;
      }
      if (!out.empty() && out.back().behavior == p.behavior && p.behavior != Behavior::kRoll) {
        out.back().u_end = p.u_end;
      } else {
        out.push_back(p);
      }
    }
    return out;
  }
  struct Piece {
    Kind kind;
    std::function<Vec2(double)> shape;  // shape(0) = 0
    double duration;
    Vec2 start{0.0, 0.0};
    std::vector<std::pair<double, double>> loops_t;  // loops' crossings in the piece's own t
    int sign = 1;
  };

  StrokeBuilder& add(Kind kind, std::function<Vec2(double)> shape, double duration) {
    Vec2 start = Vec2::Zero();
    if (!pieces_.empty()) start = pieces_.back().start + pieces_.back().shape(1.0);
    pieces_.push_back({kind, std::move(shape), duration, start, {}, 1});
    return *this;
  }

  std::vector<double> start_times() const {
    std::vector<double> start{0.0};
    for (const Piece& p : pieces_) start.push_back(start.back() + p.duration);
    return start;
  }

  Vec2 at(double u) const {
    const std::vector<double> start = start_times();
    const double t = std::clamp(u, 0.0, 1.0) * start.back();
    size_t k = 0;
    while (k + 1 < pieces_.size() && t > start[k + 1]) ++k;
    const double local = std::clamp((t - start[k]) / pieces_[k].duration, 0.0, 1.0);
    return pieces_[k].start + pieces_[k].shape(local);
  }

  std::vector<Piece> pieces_;
};

struct Case {
  std::string name;
  StrokeBuilder stroke;
};

// Tolerances on u (the stroke's parameter, [0, 1]) for dense sampling.
constexpr double kCuspTolerance = 0.01;
constexpr double kLoopTolerance = 0.01;
constexpr double kPartTolerance = 0.02;

// Whether the features match the truth; why not in *why.
bool matches(const StrokeFeatures& f, const Truth& t, double cusp_tol, double loop_tol, double part_tol,
             std::string* why) {
  std::ostringstream os;
  if (f.cusps.size() != t.cusp_u.size()) {
    os << f.cusps.size() << " cusps, expected " << t.cusp_u.size();
  } else {
    for (size_t k = 0; k < f.cusps.size(); ++k) {
      if (std::abs(f.cusps[k].u - t.cusp_u[k]) > cusp_tol)
        os << "cusp " << k << " at " << f.cusps[k].u << " expected " << t.cusp_u[k] << "; ";
    }
  }
  if (f.loops.size() != t.loops.size()) {
    os << f.loops.size() << " loops, expected " << t.loops.size() << "; ";
  } else {
    for (size_t k = 0; k < f.loops.size(); ++k) {
      const Loop& l = f.loops[k];
      const ExpectedLoop& e = t.loops[k];
      if (std::abs(l.u_enter - e.u_enter) > loop_tol || std::abs(l.u_exit - e.u_exit) > loop_tol) {
        os << "loop " << k << " " << l.u_enter << ".." << l.u_exit << " expected " << e.u_enter << ".." << e.u_exit
           << "; ";
      }
      if (std::abs(l.turning - e.sign * 2.0 * kPi) > 0.1 * 2.0 * kPi)
        os << "loop " << k << " turning " << l.turning << "; ";
    }
  }
  if (f.parts.size() != t.parts.size()) {
    os << f.parts.size() << " parts, expected " << t.parts.size() << "; ";
  } else {
    for (size_t k = 0; k < f.parts.size(); ++k) {
      const Part& p = f.parts[k];
      const Part& e = t.parts[k];
      if (p.behavior != e.behavior || std::abs(p.u_begin - e.u_begin) > part_tol ||
          std::abs(p.u_end - e.u_end) > part_tol) {
        os << "part " << k << " " << to_string(p.behavior) << " " << p.u_begin << ".." << p.u_end << " expected "
           << to_string(e.behavior) << " " << e.u_begin << ".." << e.u_end << "; ";
      }
    }
  }
  *why = os.str();
  return why->empty();
}

// A parabolic arc as a path shape (for shallow waves, whose corners are no contacts).
std::function<Vec2(double)> parabola(double width, double height) {
  return [=](double t) { return Vec2(width * t, 4.0 * height * t * (1.0 - t)); };
}

// count hops of heights ratio * width; widths shrink by `shrink` from hop to hop (a ball losing
// energy keeps its height-to-width ratio), starting at width.
StrokeBuilder& hops(StrokeBuilder& b, int count, double ratio, double width = 2.0, double shrink = 1.0,
                    double direction = 1.0) {
  for (int k = 0; k < count; ++k, width *= shrink) b.hop(width, ratio * width, direction);
  return b;
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// The catalogue: straight lines, arcs, S-curves, hops, loops and mixes, each with its truth.
std::vector<Case> catalogue() {
  std::vector<Case> cases;
  auto add = [&](const std::string& name, const StrokeBuilder& b) { cases.push_back({name, b}); };

  // Straight lines and corners far from sharp.
  add("line", StrokeBuilder().line({10.0, 0.0}));
  add("line_diagonal", StrokeBuilder().line({3.0, -4.0}, 0.3));
  add("corner_60deg", StrokeBuilder().line({5.0, 0.0}).line({2.5, 4.33}));
  add("zigzag_80deg", StrokeBuilder().line({3.0, 0.0}).line({0.52, 2.95}).line({3.0, 0.0}));

  // Circular arcs of several radii and spans.
  for (double radius : {0.5, 2.0, 10.0}) {
    for (double span_deg : {60.0, 180.0, 270.0}) {
      add("arc_r" + fmt(radius) + "_" + fmt(span_deg) + "deg",
          StrokeBuilder().arc(radius, span_deg * kPi / 180.0, 0.3, +1));
    }
  }
  // S-curves: two arcs turning opposite ways, and sine waves.
  add("s_curve_equal", StrokeBuilder().arc(1.0, kPi / 2.0, 0.0, +1).arc(1.0, kPi / 2.0, kPi / 2.0, -1));
  add("s_curve_wide", StrokeBuilder().arc(1.0, kPi, 0.0, +1).arc(3.0, 2.0 * kPi / 3.0, kPi, -1));
  add("s_curve_tight", StrokeBuilder()
                           .arc(2.0, 150.0 * kPi / 180.0, -0.5, -1)
                           .arc(0.7, 200.0 * kPi / 180.0, -0.5 - 150.0 * kPi / 180.0, +1));
  add("sine_1", StrokeBuilder().curve([](double t) { return Vec2(4.0 * t, 0.6 * std::sin(2.0 * kPi * t)); }));
  add("sine_2", StrokeBuilder().curve([](double t) { return Vec2(8.0 * t, 0.4 * std::sin(4.0 * kPi * t)); }));
  // Shallow waves: arcs meeting at corners of about 60 deg, no contacts.
  for (int count : {3, 5}) {
    StrokeBuilder b;
    for (int k = 0; k < count; ++k) b.curve(parabola(2.0, 0.3));
    add("shallow_waves_" + std::to_string(count), b);
  }

  // Hops: counts 1 to 5 (a single hop has no contact), height-to-width ratios, equal or
  // shrinking widths; very tall ones, alternating heights, right to left.
  for (int count = 1; count <= 5; ++count) {
    for (double ratio : {0.5, 0.75, 1.0}) {
      for (double shrink : {1.0, 0.8}) {
        StrokeBuilder b;
        add("hops" + std::to_string(count) + "_ratio" + fmt(ratio) + "_shrink" + fmt(shrink),
            hops(b, count, ratio, 2.0, shrink));
      }
    }
  }
  for (int count : {2, 3}) {
    StrokeBuilder b;
    add("hops" + std::to_string(count) + "_ratio1.5", hops(b, count, 1.5, 1.5));
  }
  for (int count : {2, 3, 4}) {
    StrokeBuilder b;
    for (int k = 0; k < count; ++k) b.hop(2.0, k % 2 == 0 ? 2.0 : 1.0);
    add("hops" + std::to_string(count) + "_high_low", b);
  }
  for (int count : {2, 3}) {
    StrokeBuilder b;
    add("hops" + std::to_string(count) + "_right_to_left", hops(b, count, 0.75, 3.0, 0.9, -1.0));
  }
  // Hops between stretches of path on the ground.
  {
    StrokeBuilder b;
    b.line({3.0, 0.0});
    hops(b, 2, 0.75).line({3.0, 0.0});
    add("path_hops2_path", b);
  }
  {
    StrokeBuilder b;
    b.line({2.0, 0.0}, 0.5);
    hops(b, 3, 1.0, 2.0, 0.8).line({4.0, 0.0});
    add("path_hops3_path", b);
  }
  {
    StrokeBuilder b;
    b.line({3.0, 0.0}).hop(2.0, 2.0).hop(2.0, 1.0).line({3.0, 0.0});
    add("path_high_low_path", b);
  }
  {
    StrokeBuilder b;
    b.line({2.0, 0.0});
    hops(b, 4, 0.5, 1.5).line({2.0, 0.0});
    add("path_hops4_path", b);
  }

  // Loops: 1 to 3, several sizes (r / a sets how big a loop is against the spacing), both ways,
  // with and without path before and after.
  for (int count = 1; count <= 3; ++count) {
    for (int size = 0; size < 3; ++size) {
      const double a = std::array<double, 3>{0.5, 1.0, 2.0}[static_cast<size_t>(size)];
      const double r = a * std::array<double, 3>{2.5, 3.0, 4.0}[static_cast<size_t>(size)];
      for (int sign : {+1, -1}) {
        StrokeBuilder b;
        const bool with_path = (count + size + (sign > 0)) % 2 == 0;
        if (with_path) b.line({6.0 * a, 0.0}, 0.5);
        b.loops(count, a, r, sign, count);
        if (with_path) b.line({6.0 * a, 0.0}, 0.5);
        add("loops" + std::to_string(count) + "_r" + fmt(r / a) + (sign > 0 ? "_ccw" : "_cw") +
                (with_path ? "_path" : ""),
            b);
      }
    }
  }

  // Mixes. Hops in them are kept at least 3 h along (FeatureOptions::neighborhood).
  {
    StrokeBuilder b;
    b.line({3.0, 0.0});
    hops(b, 2, 0.75).line({3.0, 0.0}).loops(1, 0.7, 2.1, +1).line({3.0, 0.0});
    add("mix_path_hops2_loop", b);
  }
  {
    StrokeBuilder b;
    b.loops(1, 0.8, 2.4, -1).line({3.0, 0.0});
    hops(b, 3, 1.0, 2.0, 0.8);
    add("mix_loop_path_hops3", b);
  }
  {
    StrokeBuilder b;
    b.line({3.0, 0.0}).loops(2, 0.6, 2.0, +1, 2.0).line({4.0, 0.0});
    hops(b, 2, 1.0, 2.5).line({4.5, 0.0});
    add("mix_loops2_hops2", b);
  }
  {
    StrokeBuilder b;
    hops(b, 3, 0.75, 2.5).line({4.0, 0.0}).loops(1, 0.8, 2.4, +1).line({4.0, 0.0});
    hops(b, 2, 0.75, 2.5);
    add("mix_hops3_loop_hops2", b);
  }
  {
    StrokeBuilder b;
    b.arc(1.5, kPi / 2.0, 0.0, +1).arc(1.5, kPi / 2.0, kPi / 2.0, -1).loops(1, 0.8, 3.2, -1).line({3.0, 0.0});
    add("mix_s_curve_loop", b);
  }
  {
    StrokeBuilder b;
    b.line({4.0, 0.0});
    hops(b, 2, 1.0, 2.5).line({3.0, 0.0}).loops(1, 1.0, 3.0, +1).line({4.0, 0.0});
    add("mix_path_hops2_path_loop_path", b);
  }

  // Hooks at the stroke's ends (the pen landing and lifting), shorter than the neighbourhood.
  add("line_hooks", StrokeBuilder().line({-0.2, 0.05}, 0.05).line({10.0, 0.0}).line({-0.2, -0.05}, 0.05));
  {
    StrokeBuilder b;
    b.line({-0.1, -0.04}, 0.05);
    hops(b, 2, 0.75).line({0.1, 0.04}, 0.05);
    add("hops2_hooks", b);
  }
  return cases;
}

// One placement of a catalogue stroke in the view plane.
struct Placement {
  std::string name;
  double angle, scale;
  Vec2 offset;
};

const std::vector<Placement>& placements() {
  static const std::vector<Placement> p{{"", 0.0, 1.0, Vec2::Zero()}, {"_turned", 1.1, 250.0, Vec2(1000.0, -2000.0)}};
  return p;
}

// ---------------------------------------------------------------------------------------------
// The catalogue.

TEST(Features, CatalogueTruthIsUnambiguous) {
  // Path stretches next to a bounce are either hooks (absorbed, < 5% of the length) or long.
  for (const Case& c : catalogue()) {
    const double shortest = c.stroke.shortest_path_next_to_bounce();
    EXPECT_GE(shortest, 0.08) << c.name;
  }
}

TEST(Features, CatalogueAutomaticChoice) {
  int right = 0, total = 0;
  std::string failures;
  for (const Case& c : catalogue()) {
    const Truth truth = c.stroke.truth();
    for (const Placement& where : placements()) {
      const Polyline2 stroke = c.stroke.sample(400, where.angle, where.scale, where.offset);
      const StrokeFeatures f = detect_features(stroke);
      ASSERT_TRUE(valid_features(f, stroke)) << c.name << where.name;
      std::string why;
      ++total;
      if (matches(f, truth, kCuspTolerance, kLoopTolerance, kPartTolerance, &why)) {
        ++right;
      } else {
        failures += "  " + c.name + where.name + ": " + why + "\n    " + describe(f) + "\n";
      }
    }
  }
  const double rate = double(right) / double(total);
  std::cout << "[ catalogue ] " << right << " / " << total << " strokes right (" << 100.0 * rate << "%)\n" << failures;
  EXPECT_GE(total, 150);
  EXPECT_GE(rate, 0.95) << failures;
}

// Each kind of truth on its own, strictly.
TEST(Features, SmoothStrokesHaveNoFeatures) {
  for (const Case& c : catalogue()) {
    if (!c.stroke.truth().cusp_u.empty() || !c.stroke.truth().loops.empty()) continue;
    for (Eigen::Index n : {50, 400}) {
      const StrokeFeatures f = detect_features(c.stroke.sample(n));
      EXPECT_TRUE(f.cusps.empty()) << c.name << " n=" << n << ": " << describe(f);
      EXPECT_TRUE(f.loops.empty()) << c.name << " n=" << n << ": " << describe(f);
      ASSERT_EQ(f.parts.size(), 1u) << c.name << " n=" << n << ": " << describe(f);
      EXPECT_EQ(f.parts[0].behavior, Behavior::kPath) << c.name;
    }
  }
}

TEST(Features, HopContactsAreCusps) {
  for (int count = 2; count <= 5; ++count) {
    StrokeBuilder b;
    hops(b, count, 0.75);
    const Truth truth = b.truth();
    const Polyline2 stroke = b.sample(300);
    const StrokeFeatures f = detect_features(stroke);
    ASSERT_EQ(f.cusps.size(), size_t(count - 1)) << describe(f);
    const double spacing = stroke.length() / 299.0;
    // Two hops of height 0.75 width meet at pi - 2 atan(1 / 3) (143 deg) between tangents; the
    // chords over the neighbourhood see the arcs bend away, so a little less.
    const double corner = kPi - 2.0 * std::atan(1.0 / 3.0);
    for (size_t k = 0; k < f.cusps.size(); ++k) {
      EXPECT_NEAR(f.cusps[k].u, truth.cusp_u[k], kCuspTolerance);
      EXPECT_LE(f.cusps[k].turn, corner + 1e-6);
      EXPECT_GE(f.cusps[k].turn, corner - 20.0 * kPi / 180.0);
      // On the ground where hop k meets hop k + 1 (the samples need not hit it).
      EXPECT_LT((f.cusps[k].point - Vec2(2.0 * double(k + 1), 0.0)).norm(), 1.5 * spacing);
    }
    ASSERT_EQ(f.parts.size(), 1u) << describe(f);
    EXPECT_EQ(f.parts[0].behavior, Behavior::kBounce);
  }
}

TEST(Features, LoopsTurnTheWayTheyAreDrawn) {
  for (int sign : {+1, -1}) {
    StrokeBuilder b;
    b.line({3.0, 0.0}).loops(2, 1.0, 3.0, sign).line({3.0, 0.0});
    const Polyline2 stroke = b.sample(400);
    const StrokeFeatures f = detect_features(stroke);
    ASSERT_EQ(f.loops.size(), 2u) << describe(f);
    for (const Loop& l : f.loops) {
      EXPECT_NEAR(l.turning, sign * 2.0 * kPi, 1e-9);
      // The crossing is where the stroke passes at u_enter and again at u_exit.
      EXPECT_LT((stroke.at(l.u_enter) - l.crossing).norm(), 0.05);
      EXPECT_LT((stroke.at(l.u_exit) - l.crossing).norm(), 0.05);
    }
    ASSERT_EQ(f.parts.size(), 5u) << describe(f);
    EXPECT_EQ(f.parts[1].behavior, Behavior::kRoll);
    EXPECT_EQ(f.parts[3].behavior, Behavior::kRoll);
  }
}

TEST(Features, EndsAreNeverCusps) {
  // A hook at each end as long as the neighbourhood's reach allows, and straight back at once.
  const FeatureOptions options;
  const double reach = 0.9 * options.neighborhood;
  StrokeBuilder b;
  b.line({-10.0 * reach, 0.0}, 0.1).line({10.0 + 20.0 * reach, 0.0}).line({-10.0 * reach, 0.0}, 0.1);
  const StrokeFeatures f = detect_features(b.sample(500));
  EXPECT_TRUE(f.cusps.empty()) << describe(f);
  // With jitter (which lengthens a slowly drawn, densely sampled hook along the stroke): pen-like
  // jitter on these hooks, heavy jitter on hooks half as long.
  StrokeBuilder half;
  half.line({-5.0 * reach, 0.0}, 0.1).line({10.0 + 10.0 * reach, 0.0}).line({-5.0 * reach, 0.0}, 0.1);
  for (const auto& [hooks, sigma] : {std::pair{b.sample(300), 0.0005}, std::pair{half.sample(300), 0.0015}}) {
    for (unsigned seed = 1; seed <= 30; ++seed) {
      const StrokeFeatures jf = detect_features(jittered(hooks, sigma * hooks.length(), seed));
      EXPECT_TRUE(jf.cusps.empty()) << "sigma " << sigma << " seed " << seed << ": " << describe(jf);
    }
  }
  // The same reversal well inside the stroke is one.
  StrokeBuilder inside;
  inside.line({5.0, 0.0}).line({-2.0, 0.3}).line({5.0, 0.3});
  EXPECT_EQ(detect_features(inside.sample(500)).cusps.size(), 2u);
}

TEST(Features, PositionsAreInDrawingTime) {
  // The second hop drawn three times slower than the first, the loop in a quarter of the time of
  // the lines around it: u is drawing time, not arc length.
  StrokeBuilder b;
  b.hop(2.0, 1.5, 1.0, 1.0)
      .hop(2.0, 1.5, 1.0, 3.0)
      .line({3.0, 0.0}, 2.0)
      .loops(1, 1.0, 3.0, +1, 0.5)
      .line({3.0, 0.0}, 2.0);
  const Truth truth = b.truth();
  const StrokeFeatures f = detect_features(b.sample(800));
  ASSERT_EQ(f.cusps.size(), 1u) << describe(f);
  EXPECT_NEAR(f.cusps[0].u, 1.0 / 8.5, kCuspTolerance);
  ASSERT_EQ(f.loops.size(), 1u) << describe(f);
  EXPECT_NEAR(f.loops[0].u_enter, truth.loops[0].u_enter, kLoopTolerance);
  EXPECT_NEAR(f.loops[0].u_exit, truth.loops[0].u_exit, kLoopTolerance);
}

TEST(Features, SmallerNeighbourhoodSeesSmallHops) {
  // Three hops 2 wide beside three loops about 20 long each: each hop is about 5% of the stroke,
  // under 3 h at the default neighbourhood (a documented limit); at h = 1% of it they bounce.
  StrokeBuilder b;
  b.line({3.0, 0.0});
  hops(b, 3, 0.75).line({3.0, 0.0}).loops(3, 1.0, 3.0, +1, 3.0).line({3.0, 0.0});
  FeatureOptions fine;
  fine.neighborhood = 0.01;
  const StrokeFeatures f = detect_features(b.sample(1500), fine);
  const Truth truth = b.truth();
  ASSERT_EQ(f.cusps.size(), 2u) << describe(f);
  for (size_t k = 0; k < 2; ++k) EXPECT_NEAR(f.cusps[k].u, truth.cusp_u[k], kCuspTolerance);
  EXPECT_EQ(f.loops.size(), 3u) << describe(f);
  int bounces = 0;
  for (const Part& p : f.parts) {
    if (p.behavior != Behavior::kBounce) continue;
    ++bounces;
    EXPECT_LT(p.u_begin, f.cusps.front().u);
    EXPECT_GT(p.u_end, f.cusps.back().u);
  }
  EXPECT_EQ(bounces, 1) << describe(f);
}

// ---------------------------------------------------------------------------------------------
// Sampling and noise.

TEST(Features, SamplingDensityDoesNotChangeCusps) {
  // Every hop stroke of the catalogue (no loops) with 10 samples a hop (20 for two hops: fewer
  // make a tall hop a triangle), against 500 samples.
  int strokes = 0;
  for (const Case& c : catalogue()) {
    const Truth truth = c.stroke.truth();
    if (truth.cusp_u.empty() || !truth.loops.empty() || c.name.find("path") != std::string::npos) continue;
    const auto coarse_n = static_cast<Eigen::Index>(10 * (truth.cusp_u.size() + 1));
    const StrokeFeatures dense = detect_features(c.stroke.sample(500));
    const StrokeFeatures coarse = detect_features(c.stroke.sample(coarse_n));
    ++strokes;
    ASSERT_EQ(coarse.cusps.size(), dense.cusps.size())
        << c.name << "\n dense:  " << describe(dense) << "\n coarse: " << describe(coarse);
    for (size_t k = 0; k < dense.cusps.size(); ++k) {
      // Within about half a coarse sample spacing.
      EXPECT_NEAR(coarse.cusps[k].u, dense.cusps[k].u, 0.6 / double(coarse_n - 1)) << c.name;
    }
    ASSERT_EQ(coarse.parts.size(), dense.parts.size()) << c.name;
    for (size_t k = 0; k < dense.parts.size(); ++k) EXPECT_EQ(coarse.parts[k].behavior, dense.parts[k].behavior);
  }
  EXPECT_GE(strokes, 10);
}

TEST(Features, SamplingDensityDoesNotChangeLoops) {
  for (int count = 1; count <= 3; ++count) {
    StrokeBuilder b;
    b.line({3.0, 0.0}).loops(count, 1.0, 3.0, +1, count).line({3.0, 0.0});
    const StrokeFeatures dense = detect_features(b.sample(1000));
    const StrokeFeatures coarse = detect_features(b.sample(40 * count + 20));
    ASSERT_EQ(dense.loops.size(), size_t(count));
    ASSERT_EQ(coarse.loops.size(), size_t(count)) << describe(coarse);
    for (size_t k = 0; k < dense.loops.size(); ++k) {
      EXPECT_NEAR(coarse.loops[k].u_enter, dense.loops[k].u_enter, 0.02);
      EXPECT_NEAR(coarse.loops[k].u_exit, dense.loops[k].u_exit, 0.02);
    }
  }
}

TEST(Features, JitterDoesNotChangeTheChoice) {
  // Seeded Gaussian jitter at 300 samples (spacing about 0.33% of the length): pen-like, 0.05% of
  // the stroke's length, and heavy, 0.15% (half the sample spacing; the recorded strokes are far
  // smoother). Features at the scale limit (hops about 3 h along) are where heavy jitter errs.
  for (const double sigma : {0.0005, 0.0015}) {
    int right = 0, total = 0;
    std::string failures;
    for (const Case& c : catalogue()) {
      const Truth truth = c.stroke.truth();
      const Polyline2 clean = c.stroke.sample(300);
      for (unsigned seed = 1; seed <= 3; ++seed) {
        const Polyline2 stroke = jittered(clean, sigma * clean.length(), seed);
        const StrokeFeatures f = detect_features(stroke);
        ASSERT_TRUE(valid_features(f, stroke)) << c.name;
        std::string why;
        ++total;
        if (matches(f, truth, 0.015, 0.015, 0.03, &why)) {
          ++right;
        } else {
          failures += "  " + c.name + " seed " + std::to_string(seed) + ": " + why + "\n";
        }
      }
    }
    const double rate = double(right) / double(total);
    std::cout << "[ jitter " << sigma << " L ] " << right << " / " << total << " strokes right (" << 100.0 * rate
              << "%)\n"
              << failures;
    EXPECT_GE(rate, 0.95) << failures;
  }
}

// ---------------------------------------------------------------------------------------------
// Knots, slivers and overlapping loops.

// A loop drawn as two arcs around a centre, with `top` drawn at its top (heading -x there), and
// the stroke crossing its own start on the way out.
StrokeBuilder loop_with_at_top(const std::function<void(StrokeBuilder&)>& top) {
  StrokeBuilder b;
  b.line({3.0, 0.0}).arc(2.0, kPi, 0.0, +1);
  top(b);
  b.arc(2.0, 0.9 * kPi, kPi, +1).line({0.0, -3.0});
  return b;
}

TEST(Features, JitterKnotsAreNotLoops) {
  // A knot about 1% of the stroke long: a tiny trochoid loop.
  auto knot = [](StrokeBuilder& b, double heading) { b.loops(1, 0.012, 0.036, +1, 0.05, heading); };
  StrokeBuilder line;
  line.line({5.0, 0.0});
  knot(line, 0.0);
  line.line({5.0, 0.0});
  const StrokeFeatures on_line = detect_features(line.sample(800));
  EXPECT_TRUE(on_line.loops.empty()) << describe(on_line);
  EXPECT_TRUE(on_line.cusps.empty()) << describe(on_line);
  // The same knot at the top of a real loop does not add its own turn to the loop's.
  const StrokeFeatures in_loop =
      detect_features(loop_with_at_top([&](StrokeBuilder& b) { knot(b, kPi); }).sample(1500));
  ASSERT_EQ(in_loop.loops.size(), 1u) << describe(in_loop);
  EXPECT_NEAR(in_loop.loops[0].turning, 2.0 * kPi, 1e-9);
}

TEST(Features, NestedLoopsGiveTheOutermost) {
  // A real (small) loop at the top of a big one: one roll through both, two turns.
  const StrokeFeatures f =
      detect_features(loop_with_at_top([](StrokeBuilder& b) { b.loops(1, 0.15, 0.6, +1, 0.5, kPi); }).sample(1500));
  ASSERT_EQ(f.loops.size(), 1u) << describe(f);
  EXPECT_NEAR(f.loops[0].turning, 4.0 * kPi, 1e-9);
}

TEST(Features, CrossingSidesOfAVAreACuspNotALoop) {
  // The pen comes down and goes back up nearly the same way, crossing its way down: the sliver
  // between the crossing and the tip is long but thin.
  StrokeBuilder b;
  b.line({1.0, -4.0}).line({0.03, 0.01}, 0.01).line({-1.6, 4.0});
  const StrokeFeatures f = detect_features(b.sample(400));
  EXPECT_TRUE(f.loops.empty()) << describe(f);
  EXPECT_EQ(f.cusps.size(), 1u) << describe(f);
}

TEST(Features, OverlappingLoopsAreEachOneLoop) {
  // Loops wider than their spacing overlap their neighbours (cursive "lll"): crossings between
  // neighbouring loops make longer candidates that partly overlap the loops themselves.
  StrokeBuilder b;
  b.line({3.0, 0.0}).loops(3, 1.0, 5.5, +1, 3.0).line({3.0, 0.0});
  const StrokeFeatures f = detect_features(b.sample(900));
  ASSERT_EQ(f.loops.size(), 3u) << describe(f);
  const Truth truth = b.truth();
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(f.loops[k].u_enter, truth.loops[k].u_enter, kLoopTolerance);
    EXPECT_NEAR(f.loops[k].u_exit, truth.loops[k].u_exit, kLoopTolerance);
  }
}

// ---------------------------------------------------------------------------------------------
// Recorded pen strokes.

TEST(FeaturesRecorded, Hops2HasOneContact) {
  // "Right to left, a high hop then a low one, meeting at a sharp cusp on the ground": the stroke
  // starts at the high hop's take-off and ends at the low hop's landing, so its one interior cusp
  // is that contact, and the whole stroke bounces.
  for (const std::string name : {"hops2_steady", "hops2_bursty"}) {
    const Polyline2 stroke = recorded_stroke(name);
    const StrokeFeatures f = detect_features(stroke);
    ASSERT_TRUE(valid_features(f, stroke)) << name;
    ASSERT_EQ(f.cusps.size(), 1u) << name << ": " << describe(f);
    EXPECT_TRUE(f.loops.empty()) << name;
    // The contact is the lowest point between the hops: the lowest sample away from the ends.
    const Points2& p = stroke.points();
    const Eigen::Index n = p.rows();
    Eigen::Index lowest = n / 5;
    for (Eigen::Index j = n / 5; j < n - n / 5; ++j) lowest = p(j, 1) < p(lowest, 1) ? j : lowest;
    EXPECT_LT((f.cusps[0].point - p.row(lowest).transpose()).norm(), 0.01 * stroke.length()) << name;
    ASSERT_EQ(f.parts.size(), 1u) << name << ": " << describe(f);
    EXPECT_EQ(f.parts[0].behavior, Behavior::kBounce);
  }
}

TEST(FeaturesRecorded, Loops2HasTwoLoops) {
  // Left to right with two loops above the line: both counter-clockwise.
  for (const std::string name : {"loops2_steady", "loops2_bursty"}) {
    const Polyline2 stroke = recorded_stroke(name);
    const StrokeFeatures f = detect_features(stroke);
    ASSERT_TRUE(valid_features(f, stroke)) << name;
    EXPECT_TRUE(f.cusps.empty()) << name << ": " << describe(f);
    ASSERT_EQ(f.loops.size(), 2u) << name << ": " << describe(f);
    for (const Loop& l : f.loops) EXPECT_NEAR(l.turning, 2.0 * kPi, 0.1 * 2.0 * kPi) << name;
    ASSERT_EQ(f.parts.size(), 5u) << name << ": " << describe(f);
    const Behavior expected[] = {Behavior::kPath, Behavior::kRoll, Behavior::kPath, Behavior::kRoll, Behavior::kPath};
    for (size_t k = 0; k < 5; ++k) EXPECT_EQ(f.parts[k].behavior, expected[k]) << name << " part " << k;
  }
}

TEST(FeaturesRecorded, ArcHasNone) {
  for (const std::string name : {"arc_steady", "arc_bursty"}) {
    const Polyline2 stroke = recorded_stroke(name);
    const StrokeFeatures f = detect_features(stroke);
    EXPECT_TRUE(f.cusps.empty()) << name << ": " << describe(f);
    EXPECT_TRUE(f.loops.empty()) << name << ": " << describe(f);
    ASSERT_EQ(f.parts.size(), 1u) << name;
    EXPECT_EQ(f.parts[0].behavior, Behavior::kPath);
  }
}

TEST(FeaturesRecorded, TimingDoesNotChangeTheGeometry) {
  // Pen timing (with bursts) or the sample index as u: the same cusps at the same samples, the
  // same loops, the same behaviours.
  for (const std::string name :
       {"arc_steady", "arc_bursty", "hops2_steady", "hops2_bursty", "loops2_steady", "loops2_bursty"}) {
    const test::RecordedStroke r = test::load_stroke(name);
    const Points2 points = r.position.rightCols<2>();
    const StrokeFeatures pen = detect_features(Polyline2(points, clean_timing(points, r.delta_time).u));
    const StrokeFeatures index = detect_features(Polyline2(points, index_parameter(points.rows())));
    ASSERT_EQ(pen.cusps.size(), index.cusps.size()) << name;
    for (size_t k = 0; k < pen.cusps.size(); ++k) EXPECT_EQ(pen.cusps[k].sample, index.cusps[k].sample) << name;
    EXPECT_EQ(pen.loops.size(), index.loops.size()) << name;
    ASSERT_EQ(pen.parts.size(), index.parts.size()) << name;
    for (size_t k = 0; k < pen.parts.size(); ++k) EXPECT_EQ(pen.parts[k].behavior, index.parts[k].behavior) << name;
  }
}

TEST(FeaturesRecorded, JitteredRecordingsKeepTheirFeatures) {
  const std::pair<const char*, std::pair<size_t, size_t>> expected[] = {
      {"hops2_steady", {1, 0}},  {"hops2_bursty", {1, 0}}, {"loops2_steady", {0, 2}},
      {"loops2_bursty", {0, 2}}, {"arc_steady", {0, 0}},   {"arc_bursty", {0, 0}}};
  for (const auto& [name, counts] : expected) {
    const Polyline2 stroke = recorded_stroke(name);
    for (unsigned seed = 1; seed <= 10; ++seed) {
      const StrokeFeatures f = detect_features(jittered(stroke, 0.001 * stroke.length(), seed));
      EXPECT_EQ(f.cusps.size(), counts.first) << name << " seed " << seed << ": " << describe(f);
      EXPECT_EQ(f.loops.size(), counts.second) << name << " seed " << seed << ": " << describe(f);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Options.

TEST(Features, OptionsAreHonoured) {
  StrokeBuilder b;
  b.line({3.0, 0.0});
  hops(b, 3, 0.75).line({3.0, 0.0}).loops(1, 1.0, 3.0, +1).line({3.0, 0.0});
  const Polyline2 stroke = b.sample(400);
  const StrokeFeatures base = detect_features(stroke);
  ASSERT_EQ(base.cusps.size(), 2u);
  ASSERT_EQ(base.loops.size(), 1u);

  FeatureOptions strict;
  strict.min_cusp_turn = 170.0 * kPi / 180.0;  // sharper than these contacts
  const StrokeFeatures no_cusps = detect_features(stroke, strict);
  EXPECT_TRUE(no_cusps.cusps.empty());
  for (const Part& p : no_cusps.parts) EXPECT_NE(p.behavior, Behavior::kBounce);

  FeatureOptions big_loops;
  big_loops.min_loop_length = 0.9;  // longer than the loop
  const StrokeFeatures no_loops = detect_features(stroke, big_loops);
  EXPECT_TRUE(no_loops.loops.empty());
  for (const Part& p : no_loops.parts) EXPECT_NE(p.behavior, Behavior::kRoll);
}

TEST(Features, BadInputThrows) {
  auto expect_one_line_error = [](const std::function<void()>& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "no exception: " << what;
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
      EXPECT_NE(msg.find("detect_features"), std::string::npos) << msg;
    }
  };
  expect_one_line_error([] { detect_features(Polyline2()); }, "empty stroke");
  Points2 p(3, 2);
  p << 0.0, 0.0, 1.0, 0.0, 2.0, 1.0;
  const Eigen::VectorXd u = Eigen::VectorXd::LinSpaced(3, 0.0, 1.0);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Points2 q = p;
    q(1, 1) = bad;
    expect_one_line_error([&] { detect_features(Polyline2(q, u)); }, "non-finite point");
  }
  Eigen::VectorXd u_inf = u;
  u_inf(2) = std::numeric_limits<double>::infinity();
  expect_one_line_error([&] { detect_features(Polyline2(p, u_inf)); }, "infinite parameter");

  const Polyline2 ok(p, u);
  const std::vector<std::function<void(FeatureOptions&)>> bad_options{
      [](FeatureOptions& o) { o.neighborhood = 0.0; },
      [](FeatureOptions& o) { o.neighborhood = 0.5; },
      [](FeatureOptions& o) { o.min_cusp_turn = 0.0; },
      [](FeatureOptions& o) { o.min_cusp_turn = 4.0; },
      [](FeatureOptions& o) { o.min_sharpness = -0.1; },
      [](FeatureOptions& o) { o.min_loop_length = std::numeric_limits<double>::quiet_NaN(); },
      [](FeatureOptions& o) { o.min_loop_roundness = 1.5; },
      [](FeatureOptions& o) { o.landing_slope = 0.0; },
      [](FeatureOptions& o) { o.min_part_length = -1.0; },
  };
  for (const auto& spoil : bad_options) {
    FeatureOptions o;
    spoil(o);
    expect_one_line_error([&] { detect_features(ok, o); }, "bad option");
  }
}

TEST(Features, DegenerateStrokes) {
  // Two points; all points at one place; repeated parameters.
  Points2 two(2, 2);
  two << 0.0, 0.0, 1.0, 1.0;
  const StrokeFeatures f2 = detect_features(Polyline2(two, Eigen::Vector2d(0.0, 1.0)));
  EXPECT_TRUE(f2.cusps.empty() && f2.loops.empty());
  ASSERT_EQ(f2.parts.size(), 1u);

  const Points2 same = Points2::Constant(5, 2, 3.0);
  const Polyline2 still(same, Eigen::VectorXd::LinSpaced(5, 0.0, 1.0));
  const StrokeFeatures fs = detect_features(still);
  EXPECT_TRUE(valid_features(fs, still));
  ASSERT_EQ(fs.parts.size(), 1u);
  EXPECT_EQ(fs.parts[0].behavior, Behavior::kPath);
}

// ---------------------------------------------------------------------------------------------
// Random strokes.

// A random mix of the catalogue's pieces (lines, arcs, hops, loops), randomly sized, sampled
// with 10 to 400 points, with jitter of up to 0.5% of its length.
Polyline2 random_composition(std::mt19937& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  StrokeBuilder b;
  const int pieces = 1 + static_cast<int>(rng() % 6);
  for (int k = 0; k < pieces; ++k) {
    // Every draw in its own statement, so the stroke does not depend on argument order.
    const double size = 0.3 + 3.0 * uni(rng), duration = 0.2 + uni(rng);
    const unsigned kind = rng() % 4, count = 1 + static_cast<unsigned>(rng() % 4);
    const double r1 = uni(rng), r2 = uni(rng), r3 = uni(rng), sign = uni(rng) < 0.5 ? 1.0 : -1.0;
    switch (kind) {
      case 0:
        b.line({size * (r1 - 0.3), size * (r2 - 0.5)}, duration);
        break;
      case 1:
        b.arc(size, 4.0 * r1, 6.3 * r2, int(sign), duration);
        break;
      case 2:
        hops(b, int(count), 0.2 + 1.3 * r1, size, 0.7 + 0.3 * r2, sign);
        break;
      default:
        b.loops(int(std::min(count, 3u)), size, size * (1.2 + 5.0 * r1), int(sign), duration, 6.3 * r3);
    }
  }
  const Eigen::Index n = 10 + static_cast<Eigen::Index>(rng() % 390);
  const double angle = 6.3 * uni(rng), sigma = 0.005 * uni(rng);
  const auto seed = static_cast<unsigned>(rng());
  const Polyline2 clean = b.sample(n, angle);
  return jittered(clean, sigma * clean.length(), seed);
}

// A random stroke of one of several kinds; u non-decreasing with repeats, spanning a range.
Polyline2 random_stroke(std::mt19937& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const int kind = static_cast<int>(rng() % 5);
  if (kind == 4) return random_composition(rng);
  const Eigen::Index n = 2 + static_cast<Eigen::Index>(rng() % (kind == 0 ? 8 : 300));
  Points2 p(n, 2);
  const double scale = std::pow(10.0, 6.0 * uni(rng) - 3.0);
  if (kind <= 1) {  // random walk (tiny or long)
    p.row(0).setZero();
    for (Eigen::Index j = 1; j < n; ++j) {
      const double dx = gauss(rng), dy = gauss(rng);
      p.row(j) = p.row(j - 1) + Eigen::RowVector2d(dx, dy);
    }
  } else if (kind == 2) {  // a random smooth curve: a few sines
    Eigen::Vector4d amp, freq, phase;
    for (int k = 0; k < 4; ++k) {
      amp(k) = gauss(rng);
      freq(k) = 1.0 + 6.0 * uni(rng);
      phase(k) = 6.3 * uni(rng);
    }
    for (Eigen::Index j = 0; j < n; ++j) {
      const double t = double(j) / double(n - 1);
      p(j, 0) = amp(0) * std::sin(freq(0) * t + phase(0)) + amp(1) * std::cos(freq(1) * t + phase(1)) + t;
      p(j, 1) = amp(2) * std::sin(freq(2) * t + phase(2)) + amp(3) * std::cos(freq(3) * t + phase(3));
    }
  } else {  // a random polyline with duplicates, collinear runs and exact reversals
    p.row(0).setZero();
    Eigen::RowVector2d dir(1.0, 0.0);
    for (Eigen::Index j = 1; j < n; ++j) {
      const double r = uni(rng);
      if (r < 0.2) {
        p.row(j) = p.row(j - 1);  // duplicate
      } else if (r < 0.5) {
        p.row(j) = p.row(j - 1) + dir;  // collinear
      } else if (r < 0.6) {
        dir = -dir;  // straight back
        p.row(j) = p.row(j - 1) + dir;
      } else {
        const double dx = gauss(rng), dy = gauss(rng);
        dir = Eigen::RowVector2d(dx, dy);
        p.row(j) = p.row(j - 1) + dir;
      }
    }
  }
  p *= scale;
  Eigen::VectorXd u(n);
  u(0) = 0.0;
  for (Eigen::Index j = 1; j < n; ++j) u(j) = u(j - 1) + (uni(rng) < 0.3 ? 0.0 : uni(rng));
  if (!(u(n - 1) > 0.0)) u(n - 1) = 1.0;
  u /= u(n - 1);
  return Polyline2(p, u);
}

TEST(Features, RandomStrokesGiveValidResults) {
  std::mt19937 rng(20150804);
  for (int trial = 0; trial < 4000; ++trial) {
    const Polyline2 stroke = random_stroke(rng);
    StrokeFeatures f;
    ASSERT_NO_THROW(f = detect_features(stroke)) << "trial " << trial;
    ASSERT_TRUE(valid_features(f, stroke)) << "trial " << trial << ": " << describe(f);
  }
}

}  // namespace
}  // namespace sts
