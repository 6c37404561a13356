#include "spacetime_sketch/features.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace sts {

const char* to_string(Behavior behavior) {
  switch (behavior) {
    case Behavior::kPath:
      return "path";
    case Behavior::kBounce:
      return "bounce";
    case Behavior::kRoll:
      return "roll";
  }
  return "?";
}

namespace {

constexpr double kPi = std::numbers::pi;

double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

// An angle brought into (-pi, pi].
double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

// ---------------------------------------------------------------------------------------------
// The stroke by arc length.

// The stroke's samples with their cumulative arc length s (s_0 = 0, s_{N-1} = L) and parameter u.
// Points are stored relative to the first sample, which keeps cross products (areas) accurate far
// from the origin.
class ArcStroke {
 public:
  explicit ArcStroke(const Polyline2& stroke) : origin_(stroke.points().row(0).transpose()) {
    const Eigen::Index n = stroke.size();
    p_.resize(n, 2);
    for (Eigen::Index k = 0; k < n; ++k) p_.row(k) = stroke.points().row(k) - origin_.transpose();
    u_ = stroke.parameters();
    s_.resize(n);
    s_(0) = 0.0;
    for (Eigen::Index k = 1; k < n; ++k) s_(k) = s_(k - 1) + (p_.row(k) - p_.row(k - 1)).norm();
  }

  Eigen::Index size() const { return p_.rows(); }
  double length() const { return s_(size() - 1); }
  double s(Eigen::Index k) const { return s_(k); }
  double segment_length(Eigen::Index k) const { return s_(k + 1) - s_(k); }
  Vec2 p(Eigen::Index k) const { return p_.row(k).transpose(); }  // relative to origin()
  const Vec2& origin() const { return origin_; }
  double u_front() const { return u_(0); }
  double u_back() const { return u_(size() - 1); }

  // c(s) relative to origin(), clamped to [0, L].
  Vec2 at(double s) const {
    const Eigen::Index n = size();
    if (s <= 0.0) return p(0);
    if (s >= length()) return p(n - 1);
    const Eigen::Index j = upper(s);  // s_(j - 1) <= s < s_(j): a segment of positive length
    const double f = (s - s_(j - 1)) / (s_(j) - s_(j - 1));
    return (1.0 - f) * p(j - 1) + f * p(j);
  }

  // u at arc length s. At samples that share one position (a pause), the middle of their u.
  double u_at(double s) const {
    const double* b = s_.data();
    const double* e = b + size();
    const Eigen::Index lo = std::lower_bound(b, e, s) - b;
    const Eigen::Index hi = std::upper_bound(b, e, s) - b;
    if (lo < hi) return 0.5 * (u_(lo) + u_(hi - 1));
    if (hi == 0) return u_front();
    if (hi == size()) return u_back();
    const double f = (s - s_(hi - 1)) / (s_(hi) - s_(hi - 1));
    return u_(hi - 1) + f * (u_(hi) - u_(hi - 1));
  }

  // The sample nearest to arc length s (the first of coincident ones).
  Eigen::Index nearest_sample(double s) const {
    const double* b = s_.data();
    Eigen::Index k = std::lower_bound(b, b + size(), s) - b;
    if (k == size()) return size() - 1;
    if (k > 0 && s - s_(k - 1) <= s_(k) - s) k = std::lower_bound(b, b + size(), s_(k - 1)) - b;
    return k;
  }

 private:
  Eigen::Index upper(double s) const {
    const double* b = s_.data();
    return std::upper_bound(b, b + size(), s) - b;
  }

  Vec2 origin_;
  Points2 p_;
  Eigen::VectorXd u_, s_;
};

// ---------------------------------------------------------------------------------------------
// Cusps.
//
// [R] The turn is read between two chords of length h, into and out of a point. The constants:
//  - kMinChord: the sides of a V are nearly straight over h, so its chords are nearly h long; a
//    chord shorter than h / 2 means the stroke folds back within h (a knot, a retrace, a hook at an
//    end) and gives no direction. Over the short and long scales of the sharpness tests, jitter
//    lengthens the polyline (a jittered stroke is longer than the pen's path) and 2 h may reach
//    over a small hop, so there only a fold to under a quarter is refused (kMinChordLoose).
//  - kMaxFurtherTurn: a V's sides are straight or bend away from it (hops), so over 2 h it turns
//    as much or less than over h; a smooth apex keeps turning (a tall parabolic hop's: ~30 deg
//    more), and so does a coarse polygon's rendering of one (~10-15 deg).
//  - kMaxTipLength: coarse sampling cuts a V's tip off into one segment with a corner at each end;
//    segments up to 1.5 h are read as such a tip (20 samples over two hops make one 1.24 h long).
//  - kEndMargin: probes stay 1.5 h from the stroke's ends, so both chords fit with room to spare
//    and a hook at an end shorter than h (made longer along the stroke by jitter) is not a V.
//  - kMergeDistance: turns closer than 1.5 h are one cusp (noise can split one corner's run, and
//    on a coarse polygon the probe of a side next to a cut tip reads the V too).
constexpr double kMinChord = 0.5;
constexpr double kMinChordLoose = 0.25;
constexpr double kMaxFurtherTurn = 10.0 * kPi / 180.0;
constexpr double kMaxTipLength = 1.5;
constexpr double kEndMargin = 1.5;
constexpr double kMergeDistance = 1.5;

double unsigned_angle(const Vec2& a, const Vec2& b) { return std::atan2(std::abs(cross2(a, b)), a.dot(b)); }

// Where a turn is measured: a point (s1 == s2) or a short segment [s1, s2] taken as one corner
// (a V's tip cut off by coarse sampling).
struct Probe {
  double s1 = 0.0, s2 = 0.0;
  double center() const { return 0.5 * (s1 + s2); }
};

// The turn in [0, pi] from the chord c(s1 - h) -> c(s1) to the chord c(s2) -> c(s2 + h); 0 when a
// chord is shorter than min_chord * h (no direction).
double chord_turn(const ArcStroke& c, const Probe& at, double h, double min_chord) {
  const Vec2 in = c.at(at.s1) - c.at(at.s1 - h);
  const Vec2 out = c.at(at.s2 + h) - c.at(at.s2);
  if (in.norm() < min_chord * h || out.norm() < min_chord * h) return 0.0;
  return unsigned_angle(in, out);
}

// Whether a segment probe is a cut-off tip: the turn happens at both of its ends (each at least
// 15% of it). A segment with all the turn at one end is a side of the V next to the tip.
bool turns_at_both_ends(const ArcStroke& c, const Probe& at, double h) {
  const Vec2 in = c.at(at.s1) - c.at(at.s1 - h);
  const Vec2 tip = c.at(at.s2) - c.at(at.s1);
  const Vec2 out = c.at(at.s2 + h) - c.at(at.s2);
  return std::min(unsigned_angle(in, tip), unsigned_angle(tip, out)) >= 0.15 * unsigned_angle(in, out);
}

// Whether the angle between a and b (unsigned_angle) is surely below the angle whose cosine and
// sine are given (in (0, pi)), without an atan2: r sin(t - phi) > 0 exactly when phi < t. Near the
// boundary it answers false, and unsigned_angle decides.
bool surely_below(const Vec2& a, const Vec2& b, double cos_t, double sin_t) {
  const double y = std::abs(cross2(a, b)), x = a.dot(b);
  return sin_t * x - cos_t * y > 1e-9 * (std::abs(x) + y);
}

// The turn a probe reads over h: 0 for a segment probe that is no cut-off tip, and 0 for a turn
// below min_turn (whose value does not matter: no cusp there; cos_min and sin_min are its cosine
// and sine).
double probe_turn(const ArcStroke& c, const Probe& at, double h, double min_turn, double cos_min, double sin_min) {
  const Vec2 in = c.at(at.s1) - c.at(at.s1 - h);
  const Vec2 out = c.at(at.s2 + h) - c.at(at.s2);
  if (in.norm() < kMinChord * h || out.norm() < kMinChord * h) return 0.0;
  if (min_turn > 0.0 && min_turn < kPi && surely_below(in, out, cos_min, sin_min)) return 0.0;
  if (at.s2 > at.s1 && !turns_at_both_ends(c, at, h)) return 0.0;
  return unsigned_angle(in, out);
}

struct CuspAt {
  Probe probe;
  double turn = 0.0;  // over h
};

// Whether a turn is concentrated at a point: over h / 3 it is still min_sharpness of itself (not
// a smooth bend), and over 2 h it grows by at most kMaxFurtherTurn (not the middle of a longer
// turn). A test whose chords fold back gives no direction and does not refuse.
bool is_sharp(const ArcStroke& c, const CuspAt& at, double h, double min_sharpness) {
  if (chord_turn(c, at.probe, h / 3.0, kMinChordLoose) < min_sharpness * at.turn) return false;
  return chord_turn(c, at.probe, 2.0 * h, kMinChordLoose) <= at.turn + kMaxFurtherTurn;
}

// Every position where a cusp could be, ordered by centre: a grid of step h / 8, every sample and
// every segment no longer than kMaxTipLength h, all kEndMargin h or more from the stroke's ends.
std::vector<Probe> cusp_probes(const ArcStroke& c, double h) {
  const double len = c.length(), margin = kEndMargin * h, step = h / 8.0;
  auto inside = [&](double s) { return s >= margin && s <= len - margin; };
  std::vector<Probe> probes;
  const auto grid = static_cast<Eigen::Index>(std::floor((len - 2.0 * margin) / step));
  for (Eigen::Index g = 0; g <= grid; ++g) probes.push_back({margin + double(g) * step, margin + double(g) * step});
  for (Eigen::Index k = 0; k < c.size(); ++k) {
    if (inside(c.s(k))) probes.push_back({c.s(k), c.s(k)});
    if (k + 1 == c.size()) continue;
    const double seg = c.segment_length(k);
    if (seg > 0.0 && seg <= kMaxTipLength * h && inside(c.s(k)) && inside(c.s(k + 1))) {
      probes.push_back({c.s(k), c.s(k + 1)});
    }
  }
  std::sort(probes.begin(), probes.end(), [](const Probe& a, const Probe& b) { return a.center() < b.center(); });
  return probes;
}

// Cusps in order: each run of consecutive probes turning at least min_cusp_turn gives its largest
// turn, if that is sharp; of two closer than kMergeDistance h, the larger turn stays.
std::vector<CuspAt> find_cusps(const ArcStroke& c, double h, const FeatureOptions& options) {
  std::vector<CuspAt> cusps;
  CuspAt best;
  bool in_run = false;
  auto end_run = [&]() {
    if (!in_run) return;
    in_run = false;
    if (!is_sharp(c, best, h, options.min_sharpness)) return;
    if (!cusps.empty() && best.probe.center() - cusps.back().probe.center() <= kMergeDistance * h) {
      if (best.turn > cusps.back().turn) cusps.back() = best;
    } else {
      cusps.push_back(best);
    }
  };
  const double cos_min = std::cos(options.min_cusp_turn), sin_min = std::sin(options.min_cusp_turn);
  for (const Probe& probe : cusp_probes(c, h)) {
    const double turn = probe_turn(c, probe, h, options.min_cusp_turn, cos_min, sin_min);
    if (turn < options.min_cusp_turn) {
      end_run();
      continue;
    }
    if (!in_run || turn > best.turn) best = {probe, turn};
    in_run = true;
  }
  end_run();
  return cusps;
}

// ---------------------------------------------------------------------------------------------
// Loops.

// A closed piece of the stroke between two passes through a crossing, in arc length, with its
// signed area and length (the turning is measured later, for the loops that pass the other tests).
struct LoopAt {
  double s_enter = 0.0, s_exit = 0.0;
  Vec2 crossing{0.0, 0.0};  // relative to the stroke's origin
  double area = 0.0, turning = 0.0;

  double length() const { return s_exit - s_enter; }
  bool contains(const LoopAt& o) const { return s_enter <= o.s_enter && o.s_exit <= s_exit; }
  bool disjoint(const LoopAt& o) const { return o.s_exit <= s_enter || o.s_enter >= s_exit; }
};

// Every proper crossing of two non-adjacent segments of positive length, as a loop. Segment
// parameters are half-open ([0, 1)), so a crossing at a shared sample is counted once; parallel
// (collinear) segments do not cross.
std::vector<LoopAt> crossing_loops(const ArcStroke& c) {
  const Eigen::Index m = c.size() - 1;
  // shoelace(k): twice the signed area swept by the edges p_0 -> ... -> p_k, about the origin.
  Eigen::VectorXd shoelace = Eigen::VectorXd::Zero(c.size());
  for (Eigen::Index k = 1; k < c.size(); ++k) shoelace(k) = shoelace(k - 1) + cross2(c.p(k - 1), c.p(k));

  // The bounding box of each block of kBlock segments: a block whose box misses segment i's box
  // holds no segment that crosses it, and is skipped whole (the same crossings, found in the same
  // order, as testing every pair; far fewer tests on a long stroke).
  constexpr Eigen::Index kBlock = 16;
  const Eigen::Index blocks = (m + kBlock - 1) / kBlock;
  std::vector<Vec2> block_lo(static_cast<size_t>(blocks)), block_hi(static_cast<size_t>(blocks));
  for (Eigen::Index b = 0; b < blocks; ++b) {
    Vec2 lo = c.p(b * kBlock), hi = lo;
    for (Eigen::Index k = b * kBlock + 1; k <= std::min(m, (b + 1) * kBlock); ++k) {
      lo = lo.cwiseMin(c.p(k));
      hi = hi.cwiseMax(c.p(k));
    }
    block_lo[static_cast<size_t>(b)] = lo;
    block_hi[static_cast<size_t>(b)] = hi;
  }
  std::vector<LoopAt> loops;
  for (Eigen::Index i = 0; i + 2 < m; ++i) {
    if (!(c.segment_length(i) > 0.0)) continue;
    const Vec2 a0 = c.p(i), a1 = c.p(i + 1), r = a1 - a0;
    const Vec2 lo = a0.cwiseMin(a1), hi = a0.cwiseMax(a1);
    for (Eigen::Index j = i + 2; j < m; ++j) {
      if (j % kBlock == 0) {
        const auto b = static_cast<size_t>(j / kBlock);
        if ((block_hi[b] - lo).minCoeff() < 0.0 || (hi - block_lo[b]).minCoeff() < 0.0) {
          j += kBlock - 1;
          continue;
        }
      }
      const Vec2 b0 = c.p(j), b1 = c.p(j + 1);
      if ((b0.cwiseMax(b1) - lo).minCoeff() < 0.0 || (hi - b0.cwiseMin(b1)).minCoeff() < 0.0) continue;
      const Vec2 v = b1 - b0;
      const double denom = cross2(r, v);
      if (!(std::abs(denom) > 1e-12 * r.norm() * v.norm())) continue;  // parallel, or v is zero
      const Vec2 q = b0 - a0;
      const double t = cross2(q, v) / denom, w = cross2(q, r) / denom;
      if (!(t >= 0.0 && t < 1.0 && w >= 0.0 && w < 1.0)) continue;
      LoopAt loop;
      loop.crossing = a0 + t * r;
      loop.s_enter = c.s(i) + t * c.segment_length(i);
      loop.s_exit = c.s(j) + w * c.segment_length(j);
      loop.area =
          0.5 * ((shoelace(j) - shoelace(i + 1)) + cross2(loop.crossing, c.p(i + 1)) + cross2(c.p(j), loop.crossing));
      loops.push_back(loop);
    }
  }
  return loops;
}

// The loop's turning, closed at the crossing, from the stroke's tangent smoothed over a window w
// (the chord from c(s - w/2) to c(s + w/2)), sampled every w/4 from s_enter to s_exit and
// unwrapped, plus the corner from the exit's direction back to the entry's. That sum is exactly a
// multiple of 2 pi; the smoothing keeps knots shorter than w from adding their own turns.
double loop_turning(const ArcStroke& c, const LoopAt& loop, double w) {
  auto direction = [&](double s, double* angle) {
    const Vec2 d = c.at(s + 0.5 * w) - c.at(s - 0.5 * w);
    if (!(d.norm() > 0.25 * w)) return false;  // crumpled at this scale: keep the last direction
    *angle = std::atan2(d.y(), d.x());
    return true;
  };
  const auto steps = static_cast<Eigen::Index>(std::ceil(loop.length() / (0.25 * w)));
  double last = 0.0, unwrapped = 0.0;
  bool started = false;
  for (Eigen::Index k = 0; k <= steps; ++k) {
    double angle = 0.0;
    if (!direction(loop.s_enter + loop.length() * double(k) / double(steps), &angle)) continue;
    if (started) unwrapped += wrap_angle(angle - last);
    last = angle;
    started = true;
  }
  return unwrapped + wrap_angle(-unwrapped);
}

// The loops worth a roll: long enough (shorter ones are jitter knots), round enough, with a
// non-zero turning number. Nested loops give way to the outermost; of two that partly overlap,
// the shorter stays. Sorted by s.
std::vector<LoopAt> select_loops(const ArcStroke& c, double h, const FeatureOptions& options) {
  const double min_length = std::max(options.min_loop_length * c.length(), 1e-12 * c.length());
  std::vector<LoopAt> candidates;
  for (LoopAt loop : crossing_loops(c)) {
    const double len = loop.length();
    if (len < min_length) continue;
    // Size: the circumference of a circle of the loop's area (a sliver is long but small).
    if (2.0 * std::sqrt(kPi * std::abs(loop.area)) < min_length) continue;
    if (4.0 * kPi * std::abs(loop.area) < options.min_loop_roundness * len * len) continue;
    loop.turning = loop_turning(c, loop, std::min(0.5 * h, len / 8.0));
    if (std::abs(loop.turning) > kPi) candidates.push_back(loop);
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const LoopAt& a, const LoopAt& b) { return a.length() < b.length(); });
  std::vector<LoopAt> chosen;
  for (const LoopAt& loop : candidates) {
    const bool crosses = std::any_of(chosen.begin(), chosen.end(),
                                     [&](const LoopAt& o) { return !o.disjoint(loop) && !loop.contains(o); });
    if (crosses) continue;
    std::erase_if(chosen, [&](const LoopAt& o) { return loop.contains(o); });
    chosen.push_back(loop);
  }
  std::sort(chosen.begin(), chosen.end(), [](const LoopAt& a, const LoopAt& b) { return a.s_enter < b.s_enter; });
  return chosen;
}

// ---------------------------------------------------------------------------------------------
// Parts.

struct Span {
  Behavior behavior = Behavior::kPath;
  double begin = 0.0, end = 0.0;  // arc length
};

// Unit vector inside a cusp's V, halving the angle between its two sides (chords of length h);
// for a V that hardly turns (a low min_cusp_turn), the normal of its incoming side.
Vec2 cusp_bisector(const ArcStroke& c, const Probe& at, double h) {
  const Vec2 back = (c.at(at.s1 - h) - c.at(at.s1)).normalized();
  const Vec2 ahead = (c.at(at.s2 + h) - c.at(at.s2)).normalized();
  const Vec2 sum = back + ahead;
  return sum.norm() > 1e-6 ? Vec2(sum.normalized()) : Vec2(-back.y(), back.x());
}

// Where the two sides of a cusp's V (its chords over h) meet: the contact with the ground, below
// a tip that coarse sampling or a rounded pen stroke cut off. The stroke's own point at the cusp
// when the sides are nearly parallel (a reversal) or meet further than h away.
Vec2 cusp_apex(const ArcStroke& c, const Probe& at, double h) {
  const Vec2 tip = c.at(at.center());
  const Vec2 a = c.at(at.s1), da = a - c.at(at.s1 - h);  // the side coming in, through a
  const Vec2 b = c.at(at.s2), db = c.at(at.s2 + h) - b;  // the side going out, through b
  const double denom = cross2(da, db);
  if (!(std::abs(denom) > 1e-3 * da.norm() * db.norm())) return tip;
  const Vec2 apex = a + (cross2(b - a, db) / denom) * da;
  return (apex - tip).norm() <= h ? apex : tip;
}

// Walks from a contact (arc length s0, ground point origin) in direction dir (+1 ahead, -1 back),
// no further than limit, and returns where the hop there lands (takes off, walking back): the
// first sample at least h from the contact where the hop, come down to half its peak height above
// the ground line (through origin, normal up), no longer descends: over the next h of stroke it
// loses less height than slope times that length (it runs on along the ground, or climbs into the
// next hop). Judged by slope, the landing does not depend on the ground line's exact height or a
// small tilt of it. A hop that keeps descending ends at limit (the stroke's end, or a loop).
double hop_end(const ArcStroke& c, double s0, const Vec2& origin, const Vec2& up, int dir, double limit, double h,
               double slope) {
  auto height = [&](double s) { return (c.at(s) - origin).dot(up); };
  double peak = 0.0;
  auto landed = [&](double s) {
    const double here = height(s);
    peak = std::max(peak, here);
    if (std::abs(s - s0) < h || !(peak > 0.0) || here > 0.5 * peak) return false;
    const double ahead = dir > 0 ? std::min(s + h, limit) : std::max(s - h, limit);
    const double run = std::abs(ahead - s);
    return run >= 0.5 * h && here - height(ahead) < slope * run;
  };
  const Eigen::Index n = c.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index k = dir > 0 ? i : n - 1 - i;
    const bool beyond_contact = dir > 0 ? c.s(k) > s0 : c.s(k) < s0;
    const bool before_limit = dir > 0 ? c.s(k) < limit : c.s(k) > limit;
    if (beyond_contact && before_limit && landed(c.s(k))) return c.s(k);
  }
  return limit;
}

// The upward normal of the ground line through contact `at`: perpendicular to the line to the
// neighbouring contact `other` of its run, on the side the V opens to; for a lone contact (or
// coincident neighbours) the bisector of its V.
Vec2 ground_up(const ArcStroke& c, const CuspAt& at, const CuspAt* other, double h) {
  const Vec2 bisector = cusp_bisector(c, at.probe, h);
  if (other == nullptr) return bisector;
  const Vec2 along = cusp_apex(c, other->probe, h) - cusp_apex(c, at.probe, h);
  if (!(along.norm() > 1e-9 * c.length())) return bisector;
  const Vec2 up = Vec2(-along.y(), along.x()).normalized();
  const double side = up.dot(bisector);
  if (std::abs(side) < 1e-6) return bisector;
  return side > 0.0 ? up : Vec2(-up);
}

// The bounce span of a run of contacts cusps[first..last] between arc lengths lo and hi: the hops
// between the contacts, the hop before the first and the hop after the last.
Span run_span(const ArcStroke& c, const std::vector<CuspAt>& cusps, size_t first, size_t last, double lo, double hi,
              double h, double slope) {
  const CuspAt& a = cusps[first];
  const CuspAt& b = cusps[last];
  const CuspAt* after_a = last > first ? &cusps[first + 1] : nullptr;
  const CuspAt* before_b = last > first ? &cusps[last - 1] : nullptr;
  const double sa = a.probe.center(), sb = b.probe.center();
  return {Behavior::kBounce, hop_end(c, sa, cusp_apex(c, a.probe, h), ground_up(c, a, after_a, h), -1, lo, h, slope),
          hop_end(c, sb, cusp_apex(c, b.probe, h), ground_up(c, b, before_b, h), +1, hi, h, slope)};
}

// One bounce span per run of contacts (consecutive cusps outside the loops, no loop between).
std::vector<Span> bounce_spans(const ArcStroke& c, const std::vector<CuspAt>& cusps, const std::vector<LoopAt>& loops,
                               double h, const FeatureOptions& options) {
  // The gap between loops that arc length s lies in (loops.size() + 1 gaps), or -1 inside a loop.
  auto gap_of = [&](double s) -> long {
    long gap = 0;
    for (const LoopAt& loop : loops) {
      if (s >= loop.s_enter && s <= loop.s_exit) return -1;
      if (loop.s_exit < s) ++gap;
    }
    return gap;
  };
  std::vector<Span> spans;
  size_t k = 0;
  while (k < cusps.size()) {
    const long gap = gap_of(cusps[k].probe.center());
    if (gap < 0) {
      ++k;
      continue;
    }
    size_t last = k;
    while (last + 1 < cusps.size() && gap_of(cusps[last + 1].probe.center()) == gap) ++last;
    const auto g = static_cast<size_t>(gap);
    const double lo = g == 0 ? 0.0 : loops[g - 1].s_exit;
    const double hi = g == loops.size() ? c.length() : loops[g].s_enter;
    spans.push_back(run_span(c, cusps, k, last, lo, hi, h, options.landing_slope));
    k = last + 1;
  }
  return spans;
}

// Rolls and bounces in order, the gaps between them filled with path.
std::vector<Span> fill_with_path(std::vector<Span> features, double length) {
  std::sort(features.begin(), features.end(), [](const Span& a, const Span& b) { return a.begin < b.begin; });
  std::vector<Span> spans;
  double at = 0.0;
  for (const Span& f : features) {
    if (f.begin > at) spans.push_back({Behavior::kPath, at, f.begin});
    spans.push_back(f);
    at = std::max(at, f.end);
  }
  if (at < length || spans.empty()) spans.push_back({Behavior::kPath, at, length});
  return spans;
}

// Path spans shorter than min_length next to a bounce become part of it.
std::vector<Span> absorb_short_paths(const std::vector<Span>& spans, double min_length) {
  std::vector<Span> out;
  for (size_t k = 0; k < spans.size(); ++k) {
    const Span& s = spans[k];
    const bool short_path = s.behavior == Behavior::kPath && s.end - s.begin < min_length;
    const bool after_bounce = !out.empty() && out.back().behavior == Behavior::kBounce;
    const bool before_bounce = k + 1 < spans.size() && spans[k + 1].behavior == Behavior::kBounce;
    if (short_path && after_bounce) {
      out.back().end = s.end;
    } else if (short_path && before_bounce) {
      out.push_back({Behavior::kBounce, s.begin, s.end});
    } else if (s.behavior == Behavior::kBounce && after_bounce) {
      out.back().end = s.end;
    } else {
      out.push_back(s);
    }
  }
  return out;
}

// The spans in u: parts that span no u are dropped, neighbours of one behaviour (not rolls, one
// per loop) merged, and the ends set exactly to the stroke's parameter range.
std::vector<Part> to_parts(const ArcStroke& c, const std::vector<Span>& spans) {
  std::vector<Part> parts;
  for (size_t k = 0; k < spans.size(); ++k) {
    const double ub = k == 0 ? c.u_front() : c.u_at(spans[k].begin);
    const double ue = k + 1 == spans.size() ? c.u_back() : c.u_at(spans[k].end);
    if (!(ue > ub)) continue;
    const Behavior b = spans[k].behavior;
    if (!parts.empty() && parts.back().behavior == b && b != Behavior::kRoll) {
      parts.back().u_end = ue;
    } else {
      parts.push_back({b, parts.empty() ? c.u_front() : parts.back().u_end, ue});
    }
  }
  if (parts.empty()) parts.push_back({Behavior::kPath, c.u_front(), c.u_back()});  // u spans a range: not reached
  parts.back().u_end = c.u_back();
  return parts;
}

void check_input(const Polyline2& stroke, const FeatureOptions& o) {
  if (stroke.size() < 2) throw std::invalid_argument("detect_features: a stroke needs at least 2 points");
  if (!stroke.points().allFinite()) throw std::invalid_argument("detect_features: the stroke has non-finite points");
  if (!stroke.parameters().allFinite()) {
    throw std::invalid_argument("detect_features: the stroke has non-finite parameters");
  }
  auto in = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  if (!(o.neighborhood > 0.0 && o.neighborhood <= 0.25)) {
    throw std::invalid_argument("detect_features: neighborhood must be in (0, 0.25]");
  }
  if (!(o.min_cusp_turn > 0.0 && o.min_cusp_turn < kPi)) {
    throw std::invalid_argument("detect_features: min_cusp_turn must be in (0, pi)");
  }
  if (!in(o.min_sharpness, 0.0, 1.0)) throw std::invalid_argument("detect_features: min_sharpness must be in [0, 1]");
  if (!in(o.min_loop_length, 0.0, 1.0)) {
    throw std::invalid_argument("detect_features: min_loop_length must be in [0, 1]");
  }
  if (!in(o.min_loop_roundness, 0.0, 1.0)) {
    throw std::invalid_argument("detect_features: min_loop_roundness must be in [0, 1]");
  }
  if (!(o.landing_slope > 0.0 && o.landing_slope < 1.0)) {
    throw std::invalid_argument("detect_features: landing_slope must be in (0, 1)");
  }
  if (!(o.min_part_length >= 0.0 && o.min_part_length < 1.0)) {
    throw std::invalid_argument("detect_features: min_part_length must be in [0, 1)");
  }
}

}  // namespace

StrokeFeatures detect_features(const Polyline2& stroke_vp, const FeatureOptions& options) {
  check_input(stroke_vp, options);
  const ArcStroke c(stroke_vp);
  StrokeFeatures out;
  const double len = c.length();
  if (!(len > 0.0)) {
    out.parts.push_back({Behavior::kPath, c.u_front(), c.u_back()});
    return out;
  }
  const double h = options.neighborhood * len;

  const std::vector<CuspAt> cusps = find_cusps(c, h, options);
  for (const CuspAt& k : cusps) {
    const double s = k.probe.center();
    out.cusps.push_back({c.u_at(s), c.nearest_sample(s), c.origin() + c.at(s), k.turn});
  }
  const std::vector<LoopAt> loops = select_loops(c, h, options);
  for (const LoopAt& l : loops) {
    out.loops.push_back({c.u_at(l.s_enter), c.u_at(l.s_exit), c.origin() + l.crossing, l.turning});
  }

  std::vector<Span> features = bounce_spans(c, cusps, loops, h, options);
  for (const LoopAt& l : loops) features.push_back({Behavior::kRoll, l.s_enter, l.s_exit});
  const std::vector<Span> spans =
      absorb_short_paths(fill_with_path(std::move(features), len), options.min_part_length * len);
  out.parts = to_parts(c, spans);
  return out;
}

}  // namespace sts
