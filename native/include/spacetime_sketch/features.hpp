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

#include <vector>

namespace sts {

// A sharp reversal of direction: the pen coming down and going back up, read as a contact.
struct Cusp {
  double u = 0.0;            // where it is, in the stroke's parameter
  Eigen::Index sample = 0;   // the stroke's sample nearest to it (by arc length)
  Vec2 point{0.0, 0.0};      // c(u), view plane
  double turn = 0.0;         // radians in [0, pi] the direction turns through (pi: straight back)
};

// A loop: the part of the stroke between its two passes through a self-intersection.
struct Loop {
  double u_enter = 0.0, u_exit = 0.0;  // the first and the second pass through the crossing
  Vec2 crossing{0.0, 0.0};             // view plane
  // The loop's total tangent turn, closed at the crossing: the turn of the direction from u_enter
  // to u_exit plus the corner at the crossing from the exit's direction back to the entry's. That
  // is 2 pi times the loop's turning number: +2 pi for a simple counter-clockwise loop (in the view
  // plane, x right, y up), -2 pi clockwise. Ignored knots inside the loop are cut out of it.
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
  // a point is the chord from h before it, the direction out the chord to h after it. Pen jitter
  // much smaller than h is averaged out; a hook at either end of the stroke shorter than h is
  // never a cusp; a smooth bend reads as a cusp only if its radius is under about 0.58 h, and
  // contacts closer than about h are read as one.
  double neighborhood = 0.03;
  // The least turn (radians) between those two directions for a cusp. A pen-drawn contact meets
  // at a rounded V: the recorded hops2 contact measures about 121 deg at h = 0.03 L, smooth turns
  // in the recorded strokes measure at most about 55 deg. Arcs meeting the ground steeper than
  // about 55 deg (a parabolic hop higher than about 0.45 of its width) make such a V.
  double min_cusp_turn = 100.0 * 3.14159265358979323846 / 180.0;
  // A cusp is sharp: measured over h / 3 it still turns at least this fraction of its turn over
  // h. A circular bend turns about three times less over h / 3 (ratio ~1/3), the pointed apex of
  // a tall parabolic hop about half as much (~0.5), a corner with straight or outward-curving
  // sides as much or more (>= 1; the recorded hops2 contact ~0.95).
  double min_sharpness = 0.7;
  // Loops smaller than this (fraction of L) are jitter knots: ignored. Both the loop's length along
  // the stroke and the circumference of a circle of its area must reach it (the second keeps out
  // the thin sliver between a hook at an end and the stroke it runs back along).
  double min_loop_length = 0.03;
  // Loops less round than this are ignored: roundness 4 pi area / length^2 is 1 for a circle,
  // about 0.45 for a 4:1 ellipse, and near 0 for the sliver a sharp V makes when its sides cross.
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
// Cusps [R]: at every position s along the stroke (a fine grid, every sample, and every segment
// no longer than 1.5 h, taken as one corner: a V's tip cut off by coarse sampling), the turn between the chord
// from c(s - h) to c(s) and the chord from c(s) to c(s + h); positions where either chord would
// leave the stroke are skipped, so the stroke's ends are never cusps. Turns of at least
// min_cusp_turn that are sharp (see min_sharpness) are grouped when closer than h; each group's
// largest turn is a cusp.
// Loops [R]: every crossing of two non-adjacent segments (O(N^2) pairs, with a bounding-box test:
// fine for a few thousand samples; collinear overlaps are not crossings) is a candidate. Candidates
// shorter than min_loop_length are jitter knots, cut out of the candidates that contain them; the
// others must have a non-zero turning number and be round enough. Among nested candidates the
// outermost is kept; of two that partly overlap, the shorter.
// Parts [R]: each loop is a kRoll part, exactly u_enter..u_exit. Cusps outside the loops are
// contacts; consecutive contacts with no loop between them form a run, and each run is one kBounce
// part: the hops between its contacts, plus the hop landing on its first contact (back to the
// take-off) and the hop leaving its last (on to the landing). Take-off and landing are found
// against the ground line through the outer contact (along the line to its neighbour in the run,
// or for a lone contact perpendicular to the bisector of its V); a hop that never comes down runs to the stroke's end or
// to the neighbouring loop. The rest is kPath; short path stretches next to a bounce are merged
// into it (min_part_length), and parts that span no u are merged into their neighbours. A cusp
// inside a loop is still reported in cusps but does not bounce.
//
// Throws std::invalid_argument for fewer than 2 samples, non-finite points or parameters, or
// options outside their ranges (each message one line). A stroke of zero length has no features
// and is one kPath part.
StrokeFeatures detect_features(const Polyline2& stroke_vp, const FeatureOptions& options = {});

}  // namespace sts
