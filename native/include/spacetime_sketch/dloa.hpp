// Dynamic lines of action (paper Sec. 4; notes §1-§3), as composable pieces.
//
// A DLOA is x(s, t): at each time t in [0, 1] a line through the points x(s_k, t). Every kind of
// DLOA answers the same question (the line at t through given parameters s), so DLOAs compose:
// a blend over an interval of influence takes two DLOAs, a trajectory correction wraps one, and
// the refinements of Sec. 5 (over-sketched keys, wave curves, twist) are further layers over a
// DLOA that stays editable underneath. Nothing is baked to points until the bake asks.
//
// All lines here are in view-plane coordinates (_vp, see geometry.hpp).
#pragma once

#include "spacetime_sketch/geometry.hpp"
#include "spacetime_sketch/path_following.hpp"

#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

namespace sts {

// A line of action in polar form (paper eq. 1-2): a root and, for each of its M segments, an angle
// against the reference axis x̄ = (1, 0) and a length. Angles are unwrapped along the line
// (neighbouring segments differ by less than π), so interpolating them never jumps by 2π.
struct PolarLine {
  Vec2 root = Vec2::Zero();
  Eigen::VectorXd angle;   // #M radians
  Eigen::VectorXd length;  // #M, >= 0
  // Cache: the unit direction (cos θ, sin θ) of each segment when known (a line made from points
  // keeps them), else empty. Code that changes `angle` other than by whole turns must clear it.
  Points2 direction;

  Eigen::Index segments() const { return angle.size(); }
  // #(M + 1) points: x_j = x_0 + sum_{n < j} l_n R(θ_n) x̄.
  Points2 points() const;
  // The polar form of #(M + 1) points (M >= 1). A zero-length segment takes its neighbour's
  // angle. Throws std::invalid_argument for fewer than 2 points or non-finite points.
  static PolarLine from_points(const Points2& points);
  double total_length() const { return length.sum(); }
  // Length-weighted mean of the segments' midpoints (the root for a line of no length).
  Vec2 centre_of_mass() const;
  // Adds 2π k to every angle, k chosen to bring the line's angles nearest to reference's (same
  // segment count): the step that keeps interpolation between two lines free of full turns.
  void unwrap_to(const PolarLine& reference);
};

// The points of a polyline at arc-length fractions s (#K values in [0, 1], clamped).
// polyline: #N by 2, N >= 2. A polyline of no length gives its first point K times.
Points2 points_at_fractions(const Points2& polyline, const Eigen::VectorXd& s);

// Linear blend in polar form: (1 - w) a + w b for angles (b unwrapped to a first), lengths and
// root. The operation behind the paper's eq. 8. a and b must have the same segment count.
PolarLine blend(const PolarLine& a, const PolarLine& b, double w);

class Dloa {
 public:
  virtual ~Dloa() = default;
  // The line at time t (in [0, 1]) through x(s_k, t); s: #K >= 2 increasing values in [0, 1].
  virtual PolarLine at(double t, const Eigen::VectorXd& s) const = 0;
};
using DloaPtr = std::shared_ptr<const Dloa>;

// How path following turns drawing speed into squash and stretch (notes §3 [R]).
struct StretchOptions {
  // 1: the stretch of the drawing; 0: rigid (rest lengths kept, no squash or stretch);
  // above 1: exaggerated. Each segment's stretch ratio r becomes r^exaggeration.
  double exaggeration = 1.0;
  // Ratios are clamped to [1 / max_stretch, max_stretch] (>= 1; infinity: no clamp).
  double max_stretch = std::numeric_limits<double>::infinity();
};

// Path following from a space-time curve (Sec. 4.2): the window w(s, t) = (1 - b) t + b s slides
// along the stroke [R: the notes' reconstruction]. With the stroke parameterised by drawing time,
// the line stretches where the pen moved fast; StretchOptions shape that. The rest length of the
// line is b times the stroke's length; segment k of a query rests at (s_{k+1} - s_k) of it.
class PathFollowingDloa : public Dloa {
 public:
  // Throws std::invalid_argument for b outside (0, 1) or bad options.
  PathFollowingDloa(Polyline2 stroke_vp, double body_ratio, StretchOptions options = {});
  PolarLine at(double t, const Eigen::VectorXd& s) const override;
  const Polyline2& stroke() const { return path_.stroke(); }
  double body_ratio() const { return path_.body_ratio(); }

 private:
  PathFollowing path_;  // the window and the stroke (and the check on b)
  double rest_length_;
  StretchOptions options_;
};

// A line that continues a path-following one behind it (issue 13, point 4: a tail behind the
// spine, on the same stroke later in time, as a body longer than the drawn window). The line it
// continues has window (1 - lead) t + lead s (lead: its body ratio); this one, of body ratio b (its
// own rest length over the stroke's), has w(s, t) = (1 - lead) t - b (1 - s): its s = 1 end is
// where the line it continues starts, and each of its points passes the stroke's points later in
// time. Where w < 0 (early frames, the body longer than the drawn window) it lies on the stroke's
// straight extension before its start, at the stroke's mean speed per unit of its parameter (so at
// its rest lengths there). Squash and stretch as PathFollowingDloa's.
class TrailingDloa : public Dloa {
 public:
  // Throws std::invalid_argument for lead outside (0, 1), b <= 0, or bad options.
  TrailingDloa(Polyline2 stroke_vp, double lead_ratio, double body_ratio, StretchOptions options = {});
  PolarLine at(double t, const Eigen::VectorXd& s) const override;
  static double window(double s, double t, double lead_ratio, double body_ratio) {
    return (1.0 - lead_ratio) * t - body_ratio * (1.0 - s);
  }

 private:
  Polyline2 stroke_;
  double lead_, b_, rest_length_, length_;
  Vec2 start_, back_;  // the stroke's first point, and the unit direction backwards from it
  StretchOptions options_;
};

// A line drawn at one time: a key of a keyframed DLOA.
struct KeyLine {
  double t = 0.0;
  Points2 points_vp;  // #N >= 2, in drawing order
};

// Keyframed lines of action (Sec. 4.1): keys at times t_k, in-betweens by cubic Hermite
// interpolation of Ψ = [Θ; L; x_0] with Catmull-Rom tangents (paper eq. 3). [R] as the notes: keys
// of any sample count are resampled at the query's parameters; a key drawn the other way round
// from the key before it (its start nearer that key's end) is reversed; angles are unwrapped from
// key to key; tangents are one-sided at the first and last key and zero at both ends of a hold
// (two neighbouring keys alike), so a hold stays still. Before the first key and after the last,
// the line holds. Local lengths are preserved: a segment as long in every key keeps that length.
//
// Looping (period > 0): the keys, all within one period from the first (t_last - t_first < period),
// repeat every `period`: at t the line is the one at t_first + ((t - t_first) mod period), and the
// interpolation runs on across the seam from the last key to the first key of the next period
// with Catmull-Rom tangents taken around the loop, so the motion is C1 there too (a flap).
class KeyframedDloa : public Dloa {
 public:
  // keys: >= 1, strictly increasing times; period: 0 (no loop) or more than the keys' span.
  // Throws std::invalid_argument otherwise.
  explicit KeyframedDloa(std::vector<KeyLine> keys, double period = 0.0);
  PolarLine at(double t, const Eigen::VectorXd& s) const override;
  const std::vector<KeyLine>& keys() const { return keys_; }

 private:
  struct Resampled {
    Eigen::VectorXd s;
    std::vector<PolarLine> lines;
  };
  std::shared_ptr<const Resampled> keys_at(const Eigen::VectorXd& s) const;

  std::vector<KeyLine> keys_;          // (looping: with the loop's neighbours each side, see the constructor)
  double period_ = 0.0, first_t_ = 0.0;
  // Keys resampled at the last query's s (queries usually share one s). Safe to query from several
  // threads: the cache is replaced whole, under the mutex, and each query keeps the one it read.
  mutable std::mutex cache_mutex_;
  mutable std::shared_ptr<const Resampled> cache_;
};

// A line drawn relative to what it hangs from (issue 13, point 3: a flap on a flying body): the
// line underneath is in the frame of the line's root and its parent (origin: the root joint's place
// in the view; x axis: the parent's direction in the view) and is carried at each time by that
// frame as it moves: rotated by the parent's turn phi(t) and moved to the root's place r(t). r and
// phi are sampled at #F even times over [0, 1] (frames) and interpolated linearly between them
// (phi unwrapped: no jump of 2 pi).
class CarriedDloa : public Dloa {
 public:
  // Throws std::invalid_argument for no samples, or r and phi of different sizes.
  CarriedDloa(DloaPtr relative, Points2 root_vp, Eigen::VectorXd phi);
  PolarLine at(double t, const Eigen::VectorXd& s) const override;
  // The carrying frame at time t: the root's place and the parent's turn.
  std::pair<Vec2, double> frame_at(double t) const;

 private:
  DloaPtr relative_;
  Points2 root_vp_;
  Eigen::VectorXd phi_;
};

// Where a blend applies (the paper's interval of influence): weight 0 up to start, rising smoothly
// (C1, smoothstep) to 1 at peak, staying 1 for `hold` (a plateau), falling back to 0 at end, 0
// after. start == peak (or peak + hold == end) gives a step up (down): use -infinity / +infinity
// for a blend that holds from the start or to the end.
struct Influence {
  double start = 0.0, peak = 0.5, end = 1.0;
  double hold = 0.0;  // >= 0; the plateau is [peak, peak + hold], within [start, end]
  double weight(double t) const;
};

// x(s, t) = blend(base, overlay, λ(t)) in polar form: the overlay takes over inside its interval
// of influence. Behind over-sketched keys (Sec. 5.1) and the hop and loop key lines (Sec. 4.2).
class BlendDloa : public Dloa {
 public:
  BlendDloa(DloaPtr base, DloaPtr overlay, Influence influence);
  PolarLine at(double t, const Eigen::VectorXd& s) const override;

 private:
  DloaPtr base_, overlay_;
  Influence influence_;
};

// A relative over-sketched key (Sec. 5.1, the paper's relative edit): the difference between a key
// line and the reference line it was drawn over, added on top of the line underneath with the
// weight of an influence. The difference is taken in polar form, segment by segment at the query's
// parameters: angles are added (the key unwrapped to the reference first), lengths scaled by their
// ratio (a reference segment of no length: the key's length added instead), and the root moved by
// the key's root offset. At weight w: angle + w Δθ, length · ratio^w, root + w Δroot. So with the
// line underneath unchanged the key is drawn exactly at full weight, and over a redrawn line the
// edit keeps its shape relative to it.
// key_vp: #N >= 2 points, matched end to end (arc-length fractions, as key lines); reference_vp:
// #R >= 2 points at line parameters reference_s (#R increasing values in [0, 1]; resampled at the
// query's s piecewise linearly in s). Throws std::invalid_argument on bad shapes.
class RelativeKeyDloa : public Dloa {
 public:
  RelativeKeyDloa(DloaPtr base, Points2 key_vp, Points2 reference_vp, Eigen::VectorXd reference_s,
                  Influence influence);
  PolarLine at(double t, const Eigen::VectorXd& s) const override;

 private:
  struct Offset {
    Eigen::VectorXd s;
    Eigen::VectorXd angle, ratio, added;  // #M each: Δθ, the length ratio (or 1), the length added (or 0)
    Vec2 root = Vec2::Zero();
  };
  std::shared_ptr<const Offset> offset_at(const Eigen::VectorXd& s) const;

  DloaPtr base_;
  Points2 key_vp_;
  Polyline2 reference_;
  Influence influence_;
  mutable std::mutex cache_mutex_;  // as KeyframedDloa's cache
  mutable std::shared_ptr<const Offset> cache_;
};

// A wave curve (Sec. 5.2; notes §4): a relative, layered refinement that travels through the line.
// The wave stroke c (in the view plane, parameterised by arc-length fraction u) is extended
// periodically, c(u + 1) = c(u) + x_ref with x_ref = c(1) - c(0), and a window of width b (the
// body's length over the wave's) slides along it: w(s, t) = b s - phase(t) (head to tail: a crest
// moves from s = 0 towards s = 1) or b s + phase(t) (tail to head), phase(t) = cycles t. Each
// segment k of the query (s_k to s_k+1) gets the angle of the wave's chord over its window,
// Δθ_k(t) = ∠(x_ref, c(w(s_k+1, t)) - c(w(s_k, t))), times amplitude and the influence's weight at
// t, added to the angle of the line underneath; lengths and the root are the line's. So the
// motion underneath stays editable (any base, any layers below), two waves add, and the wave is
// periodic in t with period 1 / cycles. Throws std::invalid_argument for a wave of fewer than 2
// points or no length, b outside (0, 1], or a non-finite cycles or amplitude.
class WaveDloa : public Dloa {
 public:
  enum class Travel { kHeadToTail, kTailToHead };
  struct Options {
    double cycles = 1.0;                // the window's turns along the wave over t in [0, 1]
    Travel travel = Travel::kHeadToTail;
    double amplitude = 1.0;             // Δθ's scale (0: no wave, negative: mirrored)
    Influence influence{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                        std::numeric_limits<double>::infinity()};  // (weight 1 everywhere)
  };
  WaveDloa(DloaPtr base, const Points2& wave_vp, double window, Options options);
  PolarLine at(double t, const Eigen::VectorXd& s) const override;
  // The wave's angles Δθ (#K - 1, before amplitude and influence) for the query s at time t.
  Eigen::VectorXd offsets(double t, const Eigen::VectorXd& s) const;

 private:
  Vec2 extended(double u) const;  // c(u) extended periodically along x_ref

  DloaPtr base_;
  Points2 wave_;
  Eigen::VectorXd arc_;  // arc-length fraction at each wave point
  Vec2 reference_;       // x_ref
  double window_;
  Options options_;
};

// Moves a DLOA's line so that its centre of mass m̂(t) follows a trajectory T(t): the paper's
// Δx(t) = T(t) - m̂(t) added to the line, weighted by an influence (1 everywhere by default).
class TrajectoryCorrection : public Dloa {
 public:
  TrajectoryCorrection(DloaPtr base, std::function<Vec2(double)> trajectory,
                       Influence influence = {-std::numeric_limits<double>::infinity(), 0.0,
                                              std::numeric_limits<double>::infinity()});
  PolarLine at(double t, const Eigen::VectorXd& s) const override;

 private:
  DloaPtr base_;
  std::function<Vec2(double)> trajectory_;
  Influence influence_;
};

}  // namespace sts
