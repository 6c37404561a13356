// One stroke read as a space-time curve (paper Sec. 4.2): path following, bouncing at its cusps
// and rolling through its loops, each for its part of the stroke, blended into one DLOA.
#pragma once

#include "spacetime_sketch/dloa.hpp"
#include "spacetime_sketch/features.hpp"

#include <optional>
#include <vector>

namespace sts {

// Which behaviour the stroke gets: automatic (from its features, part by part) or forced.
enum class BehaviorChoice { kAuto, kPath, kBounce, kRoll };

struct SpaceTimeCurveOptions {
  BehaviorChoice behavior = BehaviorChoice::kAuto;
  StretchOptions stretch;      // of the path-following surface underneath
  FeatureOptions features;     // how cusps and loops are found
  // [R] A contact lasts this fraction of the shorter of its two hops: the line stands on the
  // contact point for that long, turning from its landing pose to its take-off pose.
  double contact_fraction = 0.15;
};

// A contact of a bounce: where and when the body's base touches down.
struct Contact {
  double u = 0.0;          // stroke parameter
  double t = 0.0;          // the middle of the contact, in the DLOA's time
  double duration = 0.0;   // in the DLOA's time
  Vec2 point{0.0, 0.0};    // view plane
};

// A part of the stroke and the time it takes in the DLOA.
struct TimedPart {
  Behavior behavior = Behavior::kPath;
  double u_begin = 0.0, u_end = 0.0;
  double t_begin = 0.0, t_end = 0.0;
};

struct SpaceTimeCurve {
  DloaPtr dloa;
  StrokeFeatures features;          // what was found in the stroke
  std::vector<TimedPart> parts;     // what each part does, in order, covering t in [0, 1]
  std::vector<Contact> contacts;    // every contact of every bounce, in order
};

// The time at which the body's middle passes the stroke's parameter u in path following:
// the window's centre (1 - b) t + b / 2 = u, clamped to [0, 1].
double time_at_parameter(double u, double body_ratio);

// Builds the DLOA of a stroke. stroke_vp: the stroke in view-plane coordinates with its parameter
// u in [0, 1] (clean_timing); body_ratio: b in (0, 1). features: the stroke's features when already
// found (a moving camera re-projects the stroke but keeps what was found in the first view);
// found here otherwise. drawn_vp: the stroke as drawn (its samples, with their u), when stroke_vp
// is a line through them (followed_line): the hops' tops are the drawn ones, found on its samples;
// nullptr: found on stroke_vp.
//
// [R] The paper's copy cuts the exact construction (eq. 7-8); this follows the notes (§3):
//  - Path following underneath everywhere: PathFollowingDloa with the stretch options.
//  - Bounce, for each run of contacts: hops between take-off (the part's start), the cusps and the
//    landing (the part's end). At each contact the body stands on the contact point: a landing key
//    line (base on the point, along the incoming path reversed) turning into a take-off key line
//    (along the outgoing path) over the contact's duration. Each contact's key lines blend over
//    path following from the apex of the hop before to the apex of the hop after (BlendDloa, with
//    a plateau for the contact). In flight, the trajectory correction moves the line's centre of
//    mass along a parabola in time through its take-off position, the hop's apex (the drawn arc's
//    top: the middle of its stretch farthest from the chord between the two contacts, within 90%
//    of the farthest, on the drawn stroke's samples) at mid-flight, and its
//    landing position: Δx(t) = T(t) - m̂(t). So the drawn arc is the path the body's centre takes,
//    and the body comes down with its base on the contact points.
//  - Roll, for each loop: straight key lines tangent to the stroke at the loop's entry and exit
//    blend in around those times; inside the loop, path following curls the line along the loop
//    and the trajectory correction keeps the line's centre of mass on the stroke, so the line turns
//    through about a full turn over the loop.
// Forcing kBounce uses every cusp as a contact over the whole stroke; forcing kRoll every loop;
// forcing kPath ignores both. Throws std::invalid_argument (one line) when a forced behaviour has
// nothing to work with (no cusp to bounce on, no loop to roll through) or on bad input.
SpaceTimeCurve build_space_time_curve(const Polyline2& stroke_vp, double body_ratio,
                                      const SpaceTimeCurveOptions& options = {},
                                      const std::optional<StrokeFeatures>& features = std::nullopt,
                                      const Polyline2* drawn_vp = nullptr);

}  // namespace sts
