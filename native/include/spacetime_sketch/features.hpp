// Stroke features: the cusps and loops of a stroke, and the choice they make between path
// following, bouncing and rolling (paper Sec. 4.2; notes §3).
//
// The paper reads singular points of a stroke (cusps, where the pen turns back sharply) as
// contacts, and a loop between two passes through a self-intersection as a roll: "the geometric
// features of the stroke choose between path following, bouncing and rolling" [paper]. The copy
// gives no detector; everything below that measures or thresholds is [R].
//
// Geometry is measured by arc length along the polyline, so the pen's timing does not change what
// is found; positions are reported in the stroke's parameter u (drawing time), which is what the
// animation needs. Where u repeats (the pen paused, or timing came in bursts) a position inside a
// pause is given the middle of the pause's u.
#pragma once

#include "spacetime_sketch/geometry.hpp"

#include <numbers>
#include <vector>

namespace sts {

// A sharp reversal of direction: the pen coming down and going back up, read as a contact.
struct Cusp {
  double u = 0.0;           // where it is, in the stroke's parameter
  Eigen::Index sample = 0;  // the stroke's sample nearest to it (by arc length)
  Vec2 point{0.0, 0.0};     // c(u), view plane
  double turn = 0.0;        // radians in [0, pi] the direction turns through (pi: straight back)
};

// A loop: the part of the stroke between its two passes through a self-intersection.
struct Loop {
  double u_enter = 0.0, u_exit = 0.0;  // the first and the second pass through the crossing
  Vec2 crossing{0.0, 0.0};             // view plane
  // The loop's total tangent turn, closed at the crossing: the turn of the direction from u_enter
  // to u_exit plus the corner at the crossing from the exit's direction back to the entry's. That
  // is 2 pi times the loop's turning number: +2 pi for a simple counter-clockwise loop (in the view
  // plane, x right, y up), -2 pi clockwise, 4 pi for a loop drawn with a second one inside it. The
  // tangent is smoothed over min(h / 2, loop length / 8) (h: FeatureOptions::neighborhood), so a
  // jitter knot shorter than that adds no turn of its own.
  double turning = 0.0;
};

enum class Behavior { kPath, kBounce, kRoll };

const char* to_string(Behavior behavior);

// A stretch of the stroke and how it animates.
struct Part {
  Behavior behavior = Behavior::kPath;
  double u_begin = 0.0, u_end = 0.0;  // u_begin < u_end
};

struct StrokeFeatures {
  std::vector<Cusp> cusps;  // ordered by u; never at the stroke's ends
  std::vector<Loop> loops;  // ordered by u, pairwise disjoint
  // Ordered and consecutive (each part begins where the previous one ends), non-empty, covering
  // the stroke's whole parameter range [u_0, u_{N-1}] ([0, 1] for a stroke from clean_timing).
  std::vector<Part> parts;
};

// Thresholds of detect_features. Lengths are fractions of the stroke's arc length L, so they do
// not depend on the drawing's scale. [R] all of them: the values are chosen from the recorded
// strokes in tests/data/strokes and from the catalogue of synthetic strokes in the tests.
struct FeatureOptions {
  // The neighbourhood h over which direction is measured, as a fraction of L: the direction into
  // a point is the chord from h before it, the direction out the chord to h after it. Jitter much
  // smaller than h is averaged out; a hook at either end of the stroke shorter than h is never a
  // cusp; a smooth bend can read as a cusp only if its radius is under about 0.58 h; contacts
  // closer than 1.5 h are read as one. Because h scales with the whole stroke, features much
  // smaller than it are not seen: hops less than about 3 h along (9% of L each; with the default,
  // a stroke of more than ~10 hops, or small hops beside big loops) need a smaller neighborhood.
  // Smaller values trade away robustness to jitter and to coarse sampling.
  double neighborhood = 0.03;
  // The least turn (radians) between those two directions for a cusp. A pen-drawn contact meets
  // at a rounded V: the recorded hops2 contact reads about 124 deg, the smooth turns of the
  // recorded strokes at most about 55 deg. Two parabolic hops make such a V when higher than about
  // 0.4 of their width (sides steeper than about 60 deg); flatter hops read as path.
  double min_cusp_turn = 100.0 * std::numbers::pi / 180.0;
  // A cusp is sharp: measured over h / 3 it still turns at least this fraction of its turn over
  // h. A circular bend turns about three times less over h / 3 (ratio ~1/3), the pointed apex of
  // a tall parabolic hop about half as much (~0.5), a corner with straight or outward-curving
  // sides as much or more (>= 1; the recorded hops2 contact ~0.95). (A second test, fixed: over 2 h
  // the turn must not grow by more than 10 deg, which a smooth apex does.)
  double min_sharpness = 0.7;
  // Loops smaller than this (fraction of L) are jitter knots: ignored. Both the loop's length along
  // the stroke and the circumference of a circle of its area must reach it (the second keeps out
  // the thin sliver between a hook at an end and the stroke it runs back along).
  double min_loop_length = 0.03;
  // Loops less round than this are ignored: roundness 4 pi area / length^2 is 1 for a circle,
  // about 0.54 for a 4:1 ellipse, and near 0 for the sliver a sharp V makes when its sides cross.
  double min_loop_roundness = 0.2;
  // The hop before the first contact of a run (after the last) takes off (lands) where, below
  // half its peak height, it descends less steeply than this: height lost per length along the
  // stroke, over h (0.35: about 20 deg). A contact's sides fall at 50 deg or more (its V turns at
  // least 100 deg); a path along the ground, even on a ground line estimated 10 deg off, at about 10.
  double landing_slope = 0.35;
  // Path stretches shorter than this (fraction of L) next to a bounce are given to the bounce.
  double min_part_length = 0.05;
};

// Finds the cusps and loops of a stroke and chooses the behaviour of each part of it.
//
// stroke_vp: the stroke in view-plane coordinates with its parameter u (non-decreasing; it may
// repeat).
//
// Cusps [R]: at positions s along the stroke (a grid of step h / 8, every sample, and every
// segment up to 1.5 h long read as one corner: a V's tip cut off by coarse sampling), the turn
// between the chord from c(s - h) to c(s) and the chord from c(s) to c(s + h). Positions closer
// than 1.5 h to the stroke's ends are not probed, so the ends are never cusps. Each run of turns of
// at least min_cusp_turn gives its largest; it is a cusp if it is sharp (min_sharpness, and no
// growth over 2 h). Cusp::turn is that turn over h: a little less than the angle between the
// tangents at an ideal V whose sides curve away from it, as hops do.
// Loops [R]: every crossing of two non-adjacent segments (O(N^2) pairs with a bounding-box test,
// a few ms for a few thousand samples; collinear overlaps are not crossings) is a candidate.
// Candidates too small or too thin (min_loop_length, min_loop_roundness) or with a turning number
// of 0 are dropped. Among nested candidates the outermost is kept; of two that partly overlap
// (neighbouring loops wider than their spacing), the shorter.
// Parts [R]: each loop is a kRoll part, exactly u_enter..u_exit. Cusps outside the loops are
// contacts; consecutive contacts with no loop between them form a run, and each run is one kBounce
// part: the hops between its contacts, plus the hop landing on its first contact (back to its
// take-off) and the hop leaving its last (on to its landing). Take-off and landing are where the
// hop, below half its height above the ground line, stops descending (landing_slope), or the
// stroke's end or a loop, whichever comes first. The ground line passes through the contact (where
// the sides of its V meet) along the line to the run's next contact; for a lone contact it is
// perpendicular to the bisector of its V. The rest is kPath. Path stretches shorter than
// min_part_length next to a bounce are merged into it, and parts that span no u (a pause) into
// their neighbours. A cusp inside a loop is still reported in cusps but does not bounce.
//
// Throws std::invalid_argument for fewer than 2 samples, non-finite points or parameters, or
// options outside their ranges (each message one line). A stroke of zero length has no features
// and is one kPath part.
StrokeFeatures detect_features(const Polyline2& stroke_vp, const FeatureOptions& options = {});

}  // namespace sts
