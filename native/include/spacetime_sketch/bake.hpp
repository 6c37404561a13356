// A bake: a motion's stack of layers evaluated into a line of action, matched to a body line of
// bones at every frame (paper Sec. 4 to 6).
//
// One entry point for every kind of motion: BakeInput holds the rig (the body line, the armature
// object, the camera at every frame), the motion's base (one space-time curve, or key lines) and
// the layers on top of it, bottom first. The layers compose here, as DLOA nodes (dloa.hpp) on top
// of each other, and nowhere else: the add-on only reads strokes and settings into these arrays.
// A new kind of layer adds a Layer alternative and its node, not a new bake.
#pragma once

#include "spacetime_sketch/chain.hpp"
#include "spacetime_sketch/dloa.hpp"
#include "spacetime_sketch/key_fit.hpp"
#include "spacetime_sketch/path_following.hpp"
#include "spacetime_sketch/space_time_curve.hpp"
#include "spacetime_sketch/timing.hpp"

#include <limits>
#include <memory>
#include <variant>
#include <vector>

namespace sts {

// The rig side of a bake: the body line, where the armature object is, and the camera the lines
// are seen through, at every frame of the range (F frames; frame f has time t = f / (F - 1)).
struct Rig {
  ChainRest chain;
  Mat4 world_from_armature = Mat4::Identity();      // the armature object's matrix_world...
  std::vector<Mat4> world_from_armature_per_frame;  // ...or #F of them when the object moves
  std::vector<Camera> cameras;                      // #F, the camera at each frame (F >= 1)
  // A line whose parent moves (an arm on a baked spine, a wing on a flying body): the common
  // ancestor's parent's pose at each frame (#F, armature space), each frame matched in its own;
  // empty: chain.root_parent_pose_as at every frame.
  std::vector<Mat4> root_parent_pose_per_frame;
};

// How a space-time curve's samples get their parameter u (its clock).
enum class TimingChoice {
  kPen,        // the pen's recorded timing when usable (clean_timing), else the sample index
  kIndex,      // one step per sample, as the paper
  kArcLength,  // arc length: uniform speed, the body keeps its length
};

// A base: one stroke read as a space-time curve (Sec. 4.2): path following, bouncing at its
// cusps and rolling through its loops, as the behaviour choice says (build_space_time_curve).
struct CurveBase {
  Points3 stroke_ws;                  // #N >= 2 stroke samples, world space
  Eigen::VectorXd delta_time;         // #N pen times (seconds since the first sample), or empty
  TimingChoice timing = TimingChoice::kPen;
  StretchOptions stretch;             // squash and stretch from drawing speed: as drawn, rigid, exaggerated
  BehaviorChoice behavior = BehaviorChoice::kAuto;
  double contact_fraction = 0.15;     // how long a bounce's contact lasts (see SpaceTimeCurveOptions)
  // > 0: this line continues, behind it, the line of that body ratio following the same curve (a
  // tail behind the spine): TrailingDloa, path following throughout (behavior auto or path).
  double trail_behind = 0.0;
};

// A line drawn at one time, in world space, and the camera that saw it.
struct KeyLineWs {
  double t = 0.0;                     // its time in the bake: (frame - first) / (last - first); may lie outside [0, 1]
  Points3 points_ws;                  // #N >= 2, world space, in drawing order
  Camera camera;                      // the camera at the key's frame: the key is what it saw
};

// A base: keyframed lines of action (Sec. 4.1), projected through their own frame's camera and
// interpolated in polar form (KeyframedDloa).
struct KeyLinesBase {
  std::vector<KeyLineWs> keys;        // >= 1, strictly increasing t
  double period = 0.0;                // > 0: the keys loop every period (time units; KeyframedDloa)
  // The keys are drawn relative to what the line hangs from (a wing on a flying body): each is
  // taken in the frame of its time (the line's first joint carried by the root's parent, the
  // parent's y axis, both in the view) and carried by that frame at every frame (CarriedDloa).
  bool carried = false;
};

// An over-sketched key (Sec. 5.1): a line drawn over the body at one time. At its time the body
// lies on it (matched end to end as a key line is, turned round if drawn from the other end); over
// its interval of influence [t - before, t + after] it blends in from the motion underneath and
// back out (BlendDloa: the paper's eq. 8 in polar form, C1 at both ends).
//  - Absolute (the default) replaces the motion around its time. On a key-lines base, an
//    absolute key at a key line's time replaces that key line instead (the key lines'
//    interpolation then passes through it), as long as only over-sketch layers lie between.
//  - Relative adds its difference from `reference` (the line underneath when the key was made,
//    kept by the caller) on top of whatever lies underneath now (RelativeKeyDloa): redraw the
//    base and the edit rides on the new motion.
struct SketchedKey {
  enum class Time {
    kGiven,           // t as given (the frame it was drawn on)
    kNearestOnCurve,  // the time the body's middle passes the curve's point nearest to the key
  };
  static constexpr double kNeighbour = std::numeric_limits<double>::quiet_NaN();
  double t = 0.0;                     // kGiven: its time; must lie in [0, 1]
  Time time = Time::kGiven;
  Points3 points_ws;                  // #N >= 2, world space, in drawing order
  Camera camera;                      // the camera at the frame it was drawn on
  // The interval of influence each side of the key's time, in time units (> 0). NaN: up to the
  // neighbouring key on that side (another key of its layer, or a key line of a key-lines base),
  // or BakeInput::default_span when there is none.
  double before = kNeighbour, after = kNeighbour;
  bool relative = false;
  Points2 reference_vp;               // relative: the line underneath at its time, #R >= 2 points...
  Eigen::VectorXd reference_s;        // ...at these increasing line parameters in [0, 1] (#R)
};

// A layer of over-sketched keys. Its keys apply in time order, each on the result of the ones
// before; no two at one time.
struct SketchLayer {
  std::vector<SketchedKey> keys;
};

// A wave curve (Sec. 5.2): one stroke, drawn through `camera`, that travels through the line of
// everything below it (WaveDloa). Its window is the body's rest length in the first frame's view
// over the wave's length in its own view: the wave must be drawn at least as long as the body.
struct WaveLayer {
  Points3 points_ws;                  // #N >= 2, world space, in drawing order
  Camera camera;                      // the camera at the frame it was drawn on
  double cycles = 1.0;                // turns of the window along the wave over the motion's range
  WaveDloa::Travel travel = WaveDloa::Travel::kHeadToTail;
  double amplitude = 1.0;
  Influence influence = WaveDloa::Options{}.influence;  // in time units; weight 1 everywhere by default
};

// Twist with the two cans (Sec. 5.3, Fig. 11): cans at points of the body line (s in [0, 1]) and
// times (t in [0, 1]), each with a roll angle (radians). The twist at (s, t) is interpolated between
// the cans along the line at each of their times, then over time across those times, both by cubic
// Hermite with Catmull-Rom tangents (one-sided at the first and last, held beyond them), angles as
// numbers (no wrapping: 170 to 190 degrees goes through 180, never back through 0). A bake applies
// it after the match as a roll of each bone about its own axis by the twist at the bone's middle:
// each bone's pose becomes its matched pose times a rotation about its y axis, its children's
// channels compensating, so every joint stays exactly where the match put it while whatever hangs
// off the line (legs, wings, the mesh) turns with its bone. Twist layers add.
struct TwistCan {
  double s = 0.0, t = 0.0, angle = 0.0;
};
struct TwistLayer {
  std::vector<TwistCan> cans;         // >= 1; no two at one (s, t)
};
// The twist of a layer's cans at (s, t) (throws std::invalid_argument for no cans).
double twist_at(const std::vector<TwistCan>& cans, double s, double t);

// The kinds of layer that stack over a base (secondary lines join here).
using Layer = std::variant<SketchLayer, WaveLayer, TwistLayer>;

struct BakeInput {
  Rig rig;
  std::variant<CurveBase, KeyLinesBase> base;
  std::vector<Layer> layers;          // bottom first; a muted layer is left out by the caller
  double default_span = 0.1;          // a key's interval each side when it has no neighbour there (> 0)
};

// Where an over-sketched key ended up: its time and interval of influence as the bake used them.
struct ResolvedKey {
  double t = 0.0;
  double start = 0.0, end = 0.0;      // [start, end]: the interval of influence
  bool replaces_key_line = false;     // it took a key line's place (a key-lines base)
  bool reversed = false;              // drawn from the other end: matched the other way round
};

struct BakeResult {
  TimingResult timing;                // curves only
  double body_ratio = 0.0;            // b, measured through the first frame's camera (curves only)
  Eigen::VectorXd joint_parameters;   // #J s_i, one per joint of the line (ChainRest::joint_refs)
  // Blender's local channels, per frame f (row) and bone i (columns 10 i to 10 i + 9): rotation
  // w x y z (rotation_quaternion), scale x y z, location x y z. F by 10 n: the layout the sparse
  // key fit works in, and one gather away from the F-curves.
  Channels channels;
  Quat rotation(Eigen::Index f, int bone) const {
    const auto r = channels.block<1, 4>(f, 10 * bone);
    return Quat(r(0), r(1), r(2), r(3));
  }
  Vec3 scale(Eigen::Index f, int bone) const { return channels.block<1, 3>(f, 10 * bone + 4).transpose(); }
  Vec3 location(Eigen::Index f, int bone) const { return channels.block<1, 3>(f, 10 * bone + 7).transpose(); }
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> joints_as;  // F by 3J
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> targets_vp; // F by 2J
  int fallbacks = 0;                  // bone-frames that kept their carried pose (end-on views)
  int out_of_reach = 0;               // rigid mode: bone-frames whose target lay beyond the bone's length
  // Space-time curves: what was found in the stroke (in the first frame's view) and what each part does.
  StrokeFeatures features;
  std::vector<TimedPart> parts;
  std::vector<Contact> contacts;
  // Curves: the line the body follows in the first frame's view (smooth_polyline through the
  // stroke's samples, corners kept), with its parameter u (the stroke's u at the samples).
  Polyline2 line_vp;
  std::vector<Eigen::Index> line_corners;  // the stroke samples the line keeps as corners (line_corners())
  // Per layer of BakeInput::layers, per key in the order given: what the bake made of it.
  std::vector<std::vector<ResolvedKey>> layer_keys;
};

// The line a curve's bake makes its body follow, in one view: a C1 curve through the stroke's
// samples in that view (smooth_polyline), with a corner at each of `corners`, which are
// line_corners() of the stroke as the first view saw it: its cusps (features) and its sharp turns
// (sharp_turns), sorted.
std::vector<Eigen::Index> line_corners(const Polyline2& drawn_vp, const StrokeFeatures& features);
Polyline2 followed_line(const Polyline2& stroke_vp, const std::vector<Eigen::Index>& corners);

// A bake in two steps, for a caller with other work to do while the frames are solved (the add-on
// creates its F-curves then).
//  - The constructor does everything but the per-frame solve: it checks the input, throwing
//    std::invalid_argument with a one-line reason on bad input (fewer than 2 stroke points, an
//    unusable chain, no camera, a stroke shorter than the body, a point in a perspective camera's
//    plane, keys out of order or at one time, a key outside [0, 1], an interval that does not hold
//    its key, a key timed by a curve on a key-lines base), works out the timing, the stroke's
//    features, the line followed, the keys' times and intervals, and builds the stack of DLOAs.
//  - solve() then solves every frame and gives the result (once; it touches nothing but this
//    object, so it may run on another thread). A caller that shows its progress (and may stop)
//    solves the frames a few at a time first, in order (solve_next); solve() then solves those
//    left and finishes: the result is the same to the bit however the frames were cut, since each
//    frame is solved on its own (its targets from the stack built here) and what spans frames
//    (quaternions made continuous, twists, the counts) is done in solve(), over all of them. Frame f of F gets t = f / (F - 1) (t = 0 for a
//    single frame): a curve's body starts at the stroke's start at the first frame and ends at its
//    end at the last. Quaternions are made continuous in time (no sign flips).
//  - line_at() evaluates the stack (or its lower part) at any time without solving, for drawing
//    the line of action; line_under() gives the line underneath one key at its time: the
//    reference a relative key keeps.
// storage: a spent result whose per-frame matrices (channels, joints_as, targets_vp) the bake may
// write into when they have the right sizes, instead of allocating (a repeated bake then touches
// no fresh memory).
class Bake {
 public:
  explicit Bake(BakeInput input, BakeResult&& storage = {});
  ~Bake();
  Bake(const Bake&) = delete;
  Bake& operator=(const Bake&) = delete;

  BakeResult solve();
  // Solves the next `count` frames (those left at the most); returns how many are solved now.
  Eigen::Index solve_next(Eigen::Index count);
  Eigen::Index frames_solved() const { return frames_solved_; }
  Eigen::Index frame_count() const;  // F: the camera's frames
  const BakeInput& input() const { return in_; }
  // The line of action at time t through parameters s (#K >= 2 increasing in [0, 1]), as frame
  // f's camera sees it, with the first `layers` layers applied (all: layers >= layer count).
  // #K by 2 view-plane points.
  Points2 line_at(double t, const Eigen::VectorXd& s, size_t layers = SIZE_MAX, Eigen::Index frame = 0) const;
  // The line underneath key `key` (its index as given) of layer `layer`, at the key's time (as
  // resolved: a time from the curve too), as frame f's camera sees it: the layers below it and the
  // keys of its own layer before it in time applied, as the bake applies the key on them. What a
  // relative key keeps as its reference (the key itself may be given as absolute then: it is not
  // applied). #K by 2 view-plane points; std::invalid_argument for a key that is not there.
  Points2 line_under(size_t layer, size_t key, const Eigen::VectorXd& s, Eigen::Index frame = 0) const;
  // A curve base: the time at which the body's middle passes the point of the followed line at
  // `arc_fraction` of its length (0: its start, 1: its end), as path following times it (a twist
  // can placed at a point of the space-time curve). Throws std::invalid_argument for a base of key
  // lines or a fraction outside [0, 1].
  double time_at_curve_point(double arc_fraction) const;

 private:
  struct Stack;
  // The stack in frame f's view with the layers below `layers` applied, and of those only the
  // first `nodes` keys in stack order.
  DloaPtr stack_for(Eigen::Index frame, size_t layers, size_t nodes = SIZE_MAX) const;

  BakeInput in_;
  std::vector<Mat4> world_from_armature_;  // one per frame
  std::unique_ptr<Stack> stack_;           // the base and layers as built in the first frame's view
  Eigen::VectorXd s_;                      // the joints' parameters along the line
  BakeResult out_;                         // filled up to the per-frame matrices
  bool solved_ = false;
  bool started_ = false;                   // the per-frame matrices sized (solve_next)
  Eigen::Index frames_solved_ = 0;
};

// Both steps at once.
BakeResult bake(const BakeInput& input, BakeResult&& storage = {});

// Sparse Bezier keys for a bake (keys an animator can edit): one set of key frames for the whole
// body line, fitted to the dense per-frame channels (KeyFitResult) so that Blender's evaluation of
// the keys keeps every joint within `tolerance` of the dense solution in the camera's view, as a
// fraction of the body line's length in the view at that frame. The channels, C = 10 n, are per bone
// rotation w x y z, scale x y z, location x y z (bone i at columns 10 i ..). The error goes through
// forward kinematics (quaternions normalised as Blender does) and each frame's camera.
// forced_frames: frame indices that must be keys (contacts, part boundaries, over-sketched keys).
struct SparseBakeKeys {
  KeyFitResult fit;
  BezierHandles handles;
};
SparseBakeKeys fit_bake_keys(const BakeResult& dense, const Rig& rig, double tolerance,
                             const std::vector<int>& forced_frames = {});

}  // namespace sts
