// Sparse Bézier keys fitted to dense per-frame channels: keys an animator can edit (issue 4, point 5).
//
// The model, which is exactly what Blender's F-curves evaluate. Keys sit at integer frame indices
// k_0 = 0 < k_1 < ... < k_{K-1} = F - 1 (relative to the baked range's first frame). Each key has, per
// channel, a value v and a slope m (units per frame) shared by both sides. Its handles are written
// ALIGNED at one third of the neighbouring intervals:
//   left = (k - dl / 3, v - m dl / 3),   right = (k + dr / 3, v + m dr / 3),
// dl and dr the distances to the previous and next key. With both handles of a segment at one third
// of it, Blender's Bézier x(t) (control abscissas k_i, k_i + h/3, k_i + 2h/3, k_i + h) is linear in t,
// so solving x(t) = frame gives t = (frame - k_i) / h and the curve between two keys is exactly the
// cubic Hermite with those values and slopes. Blender stores keys in float32 and solves x(t) = frame
// in float, so its evaluation agrees with evaluate_hermite to float precision (about 1e-7 of the
// values), not to double precision. The handle lengths sum to 2/3 of each interval, so Blender's
// handle correction (BKE_fcurve_correct_bezpart) leaves them alone, and aligned handles that are
// already collinear survive Blender's handle recalculation.
//
// Channels are F by C row-major matrices: row f is frame f, column c one F-curve (a quaternion's w,
// a scale's x, ...). All channels of a fit share one set of key frames, so a chain's bones stay in
// sync in the Graph Editor and the Dope Sheet.
#pragma once

#include <Eigen/Core>

#include <functional>
#include <vector>

namespace sts {

// Per-frame channels: #F frames (rows) by #C channels (columns), row-major like numpy's (F, C).
using Channels = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Keys shared by C channels.
struct BezierKeys {
  std::vector<int> frames;  // #K frame indices, strictly increasing, from 0 to F - 1
  Channels value;           // #K by #C values at the keys
  Channels slope;           // #K by #C slopes at the keys (units per frame), both sides alike
};

// Handle coordinates of BezierKeys, for writing them to Blender (type ALIGNED, interpolation BEZIER).
// Frames are relative to frame index 0 (add the range's first frame number): they depend on the key
// spacing only, so they are the same for every channel. The first key's left handle mirrors its
// right one and the last key's right handle mirrors its left one (Blender does not use them between
// keys); a single key gets handles one third of a frame away.
struct BezierHandles {
  Eigen::VectorXd left_frame;   // #K: k - dl / 3
  Eigen::VectorXd right_frame;  // #K: k + dr / 3
  Channels left_value;          // #K by #C: v - m dl / 3
  Channels right_value;         // #K by #C: v + m dr / 3
};

// The keys' curves at every frame 0 .. frame_count - 1 (#frame_count by #C): the cubic Hermite of
// each segment, the key's value at a key frame. Throws std::invalid_argument when the keys are not
// strictly increasing from 0 to frame_count - 1 or the value and slope shapes do not match them.
Channels evaluate_hermite(const BezierKeys& keys, int frame_count);

// The handles of keys as Blender's ALIGNED handles (see BezierHandles). Throws
// std::invalid_argument for keys that are not strictly increasing or shapes that do not match.
BezierHandles handles(const BezierKeys& keys);

// The error of a reconstruction at frames first .. first + block.rows() - 1 (block holds those rows
// of the F by C reconstruction): one value >= 0 per row, in the units of the tolerance (for a bake:
// screen-space joint distance over the body line's length, through forward kinematics and the
// camera at each frame). The callback must depend on the frame and its row only, not on other rows.
using KeyFitError = std::function<Eigen::VectorXd(int first, const Eigen::Ref<const Channels>& block)>;

struct KeyFitOptions {
  // Frames that must be keys whatever the error (contacts, part boundaries), in any order; 0 and
  // F - 1 are always keys.
  std::vector<int> forced_frames;
  // Whether the result holds the F by C reconstruction (a bake does not need it; without it the
  // fit works in memory kept from one fit to the next on its thread, touching no fresh pages).
  bool keep_reconstruction = true;
};

struct KeyFitResult {
  BezierKeys keys;
  Channels reconstruction;  // #F by #C: evaluate_hermite(keys, F) (empty without keep_reconstruction)
  // #F: the callback's error at each frame of the reconstruction. At keys the reconstruction is the
  // dense row itself, so a sound callback gives 0 there; keys are never refined further.
  Eigen::VectorXd error;
  double max_error = 0.0;   // the largest of error
  int error_calls = 0;      // how many times the callback ran
  int error_frames = 0;     // how many frames it was given in all
};

// Sparse keys fitted to dense channels within tolerance.
//
// Key frames: refined greedily from {0, F - 1} and the forced frames. While some frame between keys
// has an error above tolerance, a key is inserted at the worst frame of the segment holding the
// worst error (ties: the earliest frame). Each insertion changes the slopes of three keys and so the
// curve over four segments, which alone are evaluated again and given to the callback. It stops when
// every frame's error is <= tolerance, or when every frame is a key (the reconstruction is then the
// dense channels themselves, exactly; tolerance 0 gives that unless the curve between some keys is
// already exact). At most F - 2 insertions; deterministic. The callback sees each frame about
// 3 log2(F / key spacing) times in all (about 12 times for 250 frames at 8x fewer keys than
// frames), so its cost dominates for a real error (tests/bench/key_fit_bench.cpp prints it).
//
// Values: the dense values at the keys (so the curves pass through the solved pose at every key).
//
// Slopes: key i's slope is the least-squares one over its two neighbouring segments. The segments
// [k_{i-1}, k_i] and [k_i, k_{i+1}] are fitted to the dense frames inside them with the slopes of
// k_{i-1}, k_i, k_{i+1} all free (a 3 by 3 normal system, the same matrix for every channel), and
// key i keeps its own. Why this choice: it fits the data between keys rather than a derivative at
// one frame, so it averages out jitter and gives one-sided slopes at a kink once the kink's
// neighbours are keys; unlike a global least-squares system it depends only on the key and its two
// neighbours, so a slope, and hence the curve, is a function of the key frames alone (not of the
// order of insertions) and an insertion changes the curve over four segments only, which keeps the
// refinement fast. A cubic is reproduced exactly by two keys. Slopes that no frame determines (a
// neighbour one or two frames away) take the least-squares solution nearest to the secant slopes
// (a pseudo-inverse of the 3 by 3 system), so the result is defined in every case.
//
// dense: #F by #C finite values, F >= 1, C >= 1; error: see KeyFitError; tolerance >= 0.
// Throws std::invalid_argument for empty or non-finite dense channels, a negative or NaN tolerance,
// forced frames outside 0 .. F - 1, or a callback returning the wrong number of values or a negative
// or non-finite one.
KeyFitResult fit_keys(const Eigen::Ref<const Channels>& dense, const KeyFitError& error, double tolerance,
                      const KeyFitOptions& options = {});

// The plain channel-space error: max over channels of |reconstruction - dense| at each frame.
// dense must outlive the callback.
KeyFitError channel_max_abs_error(const Eigen::Ref<const Channels>& dense);

}  // namespace sts
