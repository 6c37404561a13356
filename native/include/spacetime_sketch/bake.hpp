// The path-following bake: one stroke, one chain, one camera, a range of frames.
#pragma once

#include "spacetime_sketch/chain.hpp"
#include "spacetime_sketch/dloa.hpp"
#include "spacetime_sketch/key_fit.hpp"
#include "spacetime_sketch/path_following.hpp"
#include "spacetime_sketch/space_time_curve.hpp"
#include "spacetime_sketch/timing.hpp"

#include <memory>
#include <vector>

namespace sts {

struct PathBakeInput {
  Points3 stroke_ws;                  // #N stroke samples, world space
  Eigen::VectorXd delta_time;         // #N pen times (seconds since the first sample), or empty
  bool use_pen_timing = true;         // false: the sample index, even when pen timing exists
  bool use_arc_length = false;        // true: arc length (uniform stretch), whatever the timing
  StretchOptions stretch;             // squash and stretch from drawing speed: as drawn, rigid, exaggerated
  BehaviorChoice behavior = BehaviorChoice::kAuto;  // path following, bouncing, rolling: by part, or forced
  double contact_fraction = 0.15;     // how long a bounce's contact lasts (see SpaceTimeCurveOptions)
  ChainRest chain;
  Mat4 world_from_armature = Mat4::Identity();  // the armature object's matrix_world...
  std::vector<Mat4> world_from_armature_per_frame;  // ...or #F of them when the object moves
  std::vector<Camera> cameras;        // #F, the camera at each frame of the range (F >= 1)
};

struct PathBakeResult {
  TimingResult timing;                // path following only
  double body_ratio = 0.0;            // b, measured through the first frame's camera (path following only)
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
  // Path following: the line the body follows in the first frame's view (smooth_polyline through
  // the stroke's samples, corners kept), with its parameter u (the stroke's u at the samples).
  Polyline2 line_vp;
  std::vector<Eigen::Index> line_corners;  // the stroke samples the line keeps as corners (line_corners())
};

// The line a path-following bake makes its body follow, in one view: a C1 curve through the
// stroke's samples in that view (smooth_polyline), with a corner at each of `corners`, which are
// line_corners() of the stroke as the first view saw it: its cusps (features) and its sharp turns
// (sharp_turns), sorted.
std::vector<Eigen::Index> line_corners(const Polyline2& drawn_vp, const StrokeFeatures& features);
Polyline2 followed_line(const Polyline2& stroke_vp, const std::vector<Eigen::Index>& corners);

// Runs the bake of one stroke read as a space-time curve: path following, and bouncing at its
// cusps and rolling through its loops as the behaviour choice says (build_space_time_curve).
// Frame f of F gets t = f / (F - 1) (t = 0 for a single frame): the body starts at the stroke's
// start at the first frame and ends at its end at the last. Quaternions are made
// continuous in time (no sign flips). Throws std::invalid_argument with a one-line reason on bad
// input (fewer than 2 stroke points, an unusable chain, no camera, a stroke shorter than the
// body, a point behind a perspective camera).
// storage: a spent result whose per-frame matrices (channels, joints_as, targets_vp) the bake may
// write into when they have the right sizes, instead of allocating (a repeated bake then touches
// no fresh memory).
PathBakeResult bake_path_following(const PathBakeInput& input, PathBakeResult&& storage = {});

// bake_path_following in two steps, for a caller with other work to do while the frames are solved
// (the add-on creates its F-curves then). The constructor does everything but the per-frame
// solve: it checks the input, throwing std::invalid_argument on bad input as bake_path_following
// does, and works out the timing, the stroke's features, the line followed and the DLOA. solve()
// then solves every frame and gives the result (once; it touches nothing but this object, so it
// may run on another thread). Both steps together give exactly bake_path_following's result.
class PathBake {
 public:
  explicit PathBake(PathBakeInput input, PathBakeResult&& storage = {});
  PathBakeResult solve();
  const PathBakeInput& input() const { return in_; }

 private:
  PathBakeInput in_;
  std::vector<Mat4> world_from_armature_;  // one per frame
  SpaceTimeCurveOptions options_;
  SpaceTimeCurve curve_;                   // in the first frame's view
  Eigen::VectorXd s_;                      // the joints' parameters along the line
  PathBakeResult out_;                     // filled up to the per-frame matrices
  bool solved_ = false;
};

// A line drawn at one frame, for keyframed lines of action.
struct KeyLineWs {
  double t = 0.0;                     // its time in the bake: (frame - first) / (last - first); may lie outside [0, 1]
  Points3 points_ws;                  // #N >= 2, world space, in drawing order
  Camera camera;                      // the camera at the key's frame: the key is what it saw
};

struct KeyedBakeInput {
  std::vector<KeyLineWs> keys;        // >= 1, strictly increasing t
  ChainRest chain;
  Mat4 world_from_armature = Mat4::Identity();
  std::vector<Mat4> world_from_armature_per_frame;  // as PathBakeInput
  std::vector<Camera> cameras;        // #F, the camera at each frame of the range
};

// Keyframed lines of action (Sec. 4.1) matched to the chain at every frame: the keys, projected
// through their own frame's camera, are interpolated in polar form (KeyframedDloa) and the chain
// follows the line as drawn (its length included). Throws std::invalid_argument on bad input.
PathBakeResult bake_keyframed(const KeyedBakeInput& input, PathBakeResult&& storage = {});

// bake_keyframed in two steps, as PathBake: the constructor checks the input (throwing
// std::invalid_argument) and builds the DLOA; solve() solves every frame, once.
class KeyedBake {
 public:
  explicit KeyedBake(KeyedBakeInput input, PathBakeResult&& storage = {});
  PathBakeResult solve();
  const KeyedBakeInput& input() const { return in_; }

 private:
  KeyedBakeInput in_;
  std::vector<Mat4> world_from_armature_;
  std::unique_ptr<const KeyframedDloa> dloa_;
  PathBakeResult out_;
  bool solved_ = false;
};

// Sparse Bezier keys for a bake (keys an animator can edit): one set of key frames for the whole
// body line, fitted to the dense per-frame channels (KeyFitResult) so that Blender's evaluation of
// the keys keeps every joint within `tolerance` of the dense solution in the camera's view, as a
// fraction of the body line's length in the view at that frame. The channels, C = 10 n, are per bone
// rotation w x y z, scale x y z, location x y z (bone i at columns 10 i ..). The error goes through
// forward kinematics (quaternions normalised as Blender does) and each frame's camera.
// forced_frames: frame indices that must be keys (contacts, part boundaries).
struct SparseBakeKeys {
  KeyFitResult fit;
  BezierHandles handles;
};
SparseBakeKeys fit_bake_keys(const PathBakeResult& dense, const ChainRest& chain, const Mat4& world_from_armature,
                             const std::vector<Mat4>& world_from_armature_per_frame,
                             const std::vector<Camera>& cameras, double tolerance,
                             const std::vector<int>& forced_frames = {});

}  // namespace sts
