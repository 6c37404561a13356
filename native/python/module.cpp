// spacetime_sketch_native: the Python face of the core. Arrays in and out are numpy arrays of
// float64; matrices are row-major 4x4 (numpy's layout of Blender's Matrix). One bake entry point
// (`bake`) takes the rig, the motion's base and its layers as plain dicts (convert.cpp reads them);
// `line_at` evaluates the same stack without solving.
#include "convert.hpp"
#include "pending.hpp"
#include "spacetime_sketch/parallel.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>

namespace py = pybind11;
using sts_py::Array;

namespace {

py::object bake(const py::dict& rig, const py::dict& base, const py::sequence& layers, double default_span,
                const std::optional<double>& key_tolerance, bool background, bool check_first) {
  return sts_py::run_bake(sts_py::bake_input(rig, base, layers, default_span), key_tolerance, background, check_first);
}

sts_py::SteppedBake bake_in_steps(const py::dict& rig, const py::dict& base, const py::sequence& layers,
                                  double default_span, const std::optional<double>& key_tolerance) {
  return sts_py::SteppedBake(sts_py::bake_input(rig, base, layers, default_span), key_tolerance);
}

// The line of a prepared stack at line parameters s (default: the body line's joints), as (n, 2)
// view-plane points: `ask(prepared, params)` says which line (at a time, or under a key).
template <class Ask>
py::array_t<double> line_of_stack(const py::dict& rig, const py::dict& base, const py::sequence& layers,
                                  const std::optional<Array>& s, double default_span, Ask ask) {
  sts::BakeInput in = sts_py::bake_input(rig, base, layers, default_span);
  Eigen::VectorXd params;
  if (s) {
    if (s->ndim() != 1) throw std::invalid_argument("s must be a 1-D array of line parameters");
    params = Eigen::Map<const Eigen::VectorXd>(s->data(), s->shape(0));
  } else {
    params = in.rig.chain.joint_parameters();
  }
  sts::Points2 points;
  {
    py::gil_scoped_release release;
    const sts::Bake prepared(std::move(in));
    points = ask(prepared, params);
  }
  return sts_py::array(points.data(), {points.rows(), py::ssize_t(2)});
}

py::array_t<double> line_at(const py::dict& rig, const py::dict& base, const py::sequence& layers, double t,
                            const std::optional<Array>& s, const std::optional<size_t>& layers_applied, int frame,
                            double default_span) {
  return line_of_stack(rig, base, layers, s, default_span, [&](const sts::Bake& prepared, const Eigen::VectorXd& params) {
    return prepared.line_at(t, params, layers_applied.value_or(SIZE_MAX), frame);
  });
}

py::array_t<double> line_under(const py::dict& rig, const py::dict& base, const py::sequence& layers, size_t layer,
                               size_t key, const std::optional<Array>& s, int frame, double default_span) {
  return line_of_stack(rig, base, layers, s, default_span, [&](const sts::Bake& prepared, const Eigen::VectorXd& params) {
    return prepared.line_under(layer, key, params, frame);
  });
}

std::vector<double> times_at_curve_points(const py::dict& rig, const py::dict& base, const std::vector<double>& fractions) {
  const sts::Bake prepared(sts_py::bake_input(rig, base, py::list(), 0.1));  // (the curve set up once for all)
  std::vector<double> out;
  for (const double f : fractions) out.push_back(prepared.time_at_curve_point(f));
  return out;
}

// A body line's joints as the core takes them (ChainRest::joint_refs: in line order, coincident
// neighbours merged, the common ancestor's far end) and their parameters along the line, from the
// line's rest matrices (n, 4, 4) and lengths alone: ([(bone index, "head" | "tail")], (J,)).
py::tuple line_joints(const Array& rest_as, const std::vector<double>& length, int common, bool even_joints) {
  if (rest_as.ndim() != 3 || rest_as.shape(1) != 4 || rest_as.shape(2) != 4 ||
      rest_as.shape(0) != static_cast<py::ssize_t>(length.size()) || length.empty()) {
    throw std::invalid_argument("rest_as (n by 4 by 4) and length (n) do not match");
  }
  sts::ChainRest chain;
  for (py::ssize_t i = 0; i < rest_as.shape(0); ++i) {
    chain.rest_as.push_back(Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(rest_as.data() + 16 * i));
  }
  chain.length = length;
  chain.common = common;
  chain.even_joints = even_joints;
  if (common < 0 || common >= chain.bone_count()) throw std::invalid_argument("the common ancestor is not a bone of the line");
  py::list refs;
  for (const auto& ref : chain.joint_refs()) refs.append(py::make_tuple(ref.bone, ref.tail ? "tail" : "head"));
  const Eigen::VectorXd s = chain.joint_parameters();
  return py::make_tuple(refs, sts_py::array(s.data(), {s.size()}));
}

py::array_t<double> joint_parameters(const py::dict& rig) {
  const Eigen::VectorXd s = sts_py::rig_input(rig).chain.joint_parameters();
  return sts_py::array(s.data(), {s.size()});
}

// Each bone's armature-space pose at each frame of a bake's channels (F, n, 10): (F, n, 4, 4), the
// line's root's parent posed as the rig says (one pose per frame when it moves). What Blender's
// evaluation gives a plain chain keyed with those channels.
py::array_t<double> poses_as(const py::dict& rig, const Array& channels) {
  const sts::Rig r = sts_py::rig_input(rig);
  const int n = r.chain.bone_count();
  if (channels.ndim() != 3 || channels.shape(1) != n || channels.shape(2) != 10) {
    throw std::invalid_argument("channels (F by bones by 10) has the wrong shape");
  }
  const py::ssize_t frames = channels.shape(0);
  if (!r.root_parent_pose_per_frame.empty() && static_cast<py::ssize_t>(r.root_parent_pose_per_frame.size()) != frames) {
    throw std::invalid_argument("the rig's parent poses and the channels have different frame counts");
  }
  sts::ChainSolver solver(r.chain);
  py::array_t<double> out({frames, py::ssize_t(n), py::ssize_t(4), py::ssize_t(4)});
  double* o = out.mutable_data();
  std::vector<sts::ChainSolver::BonePose> poses;
  sts::Points3 joints;
  for (py::ssize_t f = 0; f < frames; ++f) {
    if (!r.root_parent_pose_per_frame.empty()) solver.set_root_parent_pose(r.root_parent_pose_per_frame[static_cast<size_t>(f)]);
    solver.forward_kinematics(channels.data() + f * n * 10, &poses, &joints);
    for (int b = 0; b < n; ++b, o += 16) {
      sts::Mat4 m = sts::Mat4::Identity();
      m.topLeftCorner<3, 3>() = poses[static_cast<size_t>(b)].lin;
      m.topRightCorner<3, 1>() = poses[static_cast<size_t>(b)].t;
      Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> into(o);
      into = m;
    }
  }
  return out;
}

// The line a curve's bake follows in one view (sts::followed_line), from the stroke in that view
// and its u; corners: the bake's line_corners, or None to find them in this view.
py::tuple followed_line(const Array& points_vp, const Array& u, const std::optional<std::vector<Eigen::Index>>& corners) {
  if (points_vp.ndim() != 2 || points_vp.shape(1) != 2) throw std::invalid_argument("points_vp (N by 2) has the wrong shape");
  if (u.ndim() != 1 || u.shape(0) != points_vp.shape(0)) throw std::invalid_argument("u (N) has the wrong shape");
  const sts::Polyline2 drawn(Eigen::Map<const sts::Points2>(points_vp.data(), points_vp.shape(0), 2),
                             Eigen::Map<const Eigen::VectorXd>(u.data(), u.shape(0)));
  const std::vector<Eigen::Index> at = corners ? *corners : sts::line_corners(drawn, sts::detect_features(drawn));
  const sts::Polyline2 line = sts::followed_line(drawn, at);
  return py::make_tuple(sts_py::array(line.points().data(), {line.size(), py::ssize_t(2)}),
                        sts_py::array(line.parameters().data(), {line.size()}), at);
}

py::tuple clean_timing(const Array& points, const std::optional<Array>& delta_time) {
  if (points.ndim() != 2) throw std::invalid_argument("points must be N by D");
  Eigen::MatrixXd p = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      points.data(), points.shape(0), points.shape(1));
  Eigen::VectorXd dt;
  if (delta_time) dt = Eigen::Map<const Eigen::VectorXd>(delta_time->data(), delta_time->size());
  const sts::TimingResult r = sts::clean_timing(p, dt);
  return py::make_tuple(sts_py::array(r.u.data(), {r.u.size()}), sts::to_string(r.source), r.note, r.samples_retimed,
                        r.duration);
}

constexpr const char* kBakeDoc = R"(A motion matched to a body line of bones at every frame: its base and
layers evaluated into a line of action (the layers compose in the core, bottom first) and the
chain solved to it in closed form, as the camera sees it.

rig (dict): the body line, the armature object and the cameras.
  rest_as: n by 4 by 4 bone rest matrices (Bone.matrix_local), n bones in line order from the
  start bone to the end bone; length: n bone lengths; inherit_scale: n of Bone.inherit_scale
  ("FULL", "FIX_SHEAR", "AVERAGE", "ALIGNED", "NONE", "NONE_LEGACY"; True/False mean FULL/NONE);
  inherit_rotation, local_location, connected: n flags each (optional: Blender's defaults);
  common: the index of the two ends' common ancestor (0 for a plain chain from a root bone down;
  bones before it are each the child of the next, bones after it each the child of the previous);
  root_parent_pose_as, root_parent_rest_as: the common ancestor's parent's pose and rest matrices
  (optional: identity); world_from_armature: 4 by 4, or F by 4 by 4 when the object moves;
  world_from_camera: F by 4 by 4, one per frame; orthographic: bool; joints: "length" (by rest
  length, default) or "even"; bone_stretch: "stretch" (default, the paper), "volume" (the other
  axes by 1/sqrt) or "rigid" (lengths kept, depth solved).
base (dict): {"kind": "curve", "stroke_ws": N by 3, "delta_time": N or None, "timing": "pen" |
  "index" | "arc", "stretch": 1 as drawn / 0 rigid / > 1 exaggerated, "max_stretch": ratio clamp,
  "behavior": "auto" | "path" | "bounce" | "roll"}, or {"kind": "key_lines", "lines_ws": K arrays
  N_k by 3, "t": K increasing times ((frame - first) / (last - first)), "world_from_camera": K by
  4 by 4, the camera at each key's frame, "period": optional, > 0: the keys loop every period (time
  units), C1 across the seam}.
layers (list of dicts, bottom first; leave muted ones out): {"kind": "sketch", "keys": [{"t": time,
  "time": "given" (default) or "curve" (the time the body's middle passes the curve's point
  nearest to the key), "points_ws": N by 3, "world_from_camera": 4 by 4 at the key's frame,
  "before", "after": the interval of influence each side in time units (None: up to the
  neighbouring key, else default_span), "relative": bool, "reference_vp": R by 2 and
  "reference_s": R (relative keys: the line underneath when the key was made, see line_at)}]}, or
  {"kind": "wave", "points_ws": N by 3, "world_from_camera": 4 by 4 at the frame it was drawn on,
  "cycles": turns over the range (1), "travel": "head_to_tail" (default) or "tail_to_head",
  "amplitude": scale of its angles (1), "influence": (start, peak, hold, end) in time units (the
  weight rises from start to peak, holds, falls to 0 at end; omitted: 1 everywhere)}, or {"kind":
  "twist", "cans": K by 3 (s along the line in [0, 1], t, roll angle in radians)}: each bone rolled
  about its own axis after the match by the cans' twist at its middle (joints unchanged).
default_span: a key's interval each side when it has no neighbour there (time units).
key_tolerance: when given, also fit sparse Bezier keys (one set of key frames for the whole line,
  contacts, part boundaries and over-sketched keys among them) keeping every joint within
  key_tolerance of the line's length in the view of the dense solution; the result's "sparse" then
  holds frames (K,), left_frame / right_frame (K,) handle frame indices, "channels" and per group
  ("rotation", "scale", "location") dicts of value, left_value, right_value, plus max_error.
background: when true, the input is checked here (ValueError on bad input), then the frames are
  solved on a background thread and a PendingBake is returned at once: its result() waits for the
  solve and gives the dict (or raises ValueError), so the caller can do other work meanwhile.
check_first: false to check the input on the background thread too (only the dicts are read
  here): its errors are then raised by result(), and the caller's work starts sooner.

Returns a dict: channels (F, n, 10) with views location (F, n, 3), rotation (F, n, 4; w x y z),
scale (F, n, 3) of Blender's local channels; joints_as (F, J, 3) solved joints in armature space;
targets_vp (F, J, 2); joint_bones: J of (bone index, "head" or "tail"); u; body_ratio;
joint_parameters; timing_source; timing_note; samples_retimed; fallbacks; out_of_reach; parts
(behavior, u and t ranges), contacts (u, t, duration, point_vp), cusps, loops; line_vp, line_u,
line_corners (curves: the line followed); layer_keys: per layer, per key as given, its t, start,
end, replaces_key_line and reversed.
Raises ValueError with a one-line reason on bad input.)";

}  // namespace

void bind_key_fit(py::module_& m);  // key_fit_binding.cpp

PYBIND11_MODULE(spacetime_sketch_native, m) {
  m.doc() = "Space-Time Sketch core: dynamic lines of action from strokes, matched to bone chains.";
  m.attr("__version__") = STS_VERSION;
  // SPACETIME_SKETCH_THREADS: the most threads a bake uses (a render farm running a Blender per
  // core sets 1); unset or 0: the machine's threads, at most 4.
  if (const char* threads = std::getenv("SPACETIME_SKETCH_THREADS")) sts::set_max_threads(std::atoi(threads));
  m.def("max_threads", &sts::max_threads, "The most threads a bake uses (SPACETIME_SKETCH_THREADS, or set_max_threads).");
  m.def("set_max_threads", &sts::set_max_threads, py::arg("threads"),
        "Sets the most threads a bake uses (at most 4; 0 or less: the default). Results do not depend on it.");
  m.def("clean_timing", &clean_timing, py::arg("points"), py::arg("delta_time") = py::none(),
        R"(Parameter u in [0, 1] of each stroke sample, from the pen's timing when it is usable.

Returns (u, source, note, samples_retimed, duration); source is "pen", "index", or "arc length" (pen
timing in bursts that hold most of the drawing's time); duration: how long the drawing took in seconds
once cleaned (pen timing, bursty too; 0 otherwise).)");
  m.def("followed_line", &followed_line, py::arg("points_vp"), py::arg("u"), py::arg("corners") = py::none(),
        R"(The line a curve's bake makes the body follow, in one view: a C1 curve through the
stroke's samples (N x 2 view-plane points, their u), with corners at the given samples (a bake's
"line_corners"; None: the cusps and sharp turns found here).

Returns (points M x 2, u M, corners).)");
  py::class_<sts_py::PendingBake>(m, "PendingBake",
                                  "A bake whose input was accepted and whose frames are being solved in the background.")
      .def("done", &sts_py::PendingBake::done, "Whether the solve has finished (result() would not wait).")
      .def("constant_channels", &sts_py::PendingBake::constant_channels,
           "Waits for the frames (not the key fit) and gives (constant, value): per channel of the result's "
           "(F, n, 10) block, flattened, whether it keeps one value over every frame, and that value.")
      .def("result", &sts_py::PendingBake::result,
           "Waits for the solve (releasing the GIL) and gives the bake's result dict, once; raises ValueError if the "
           "solve failed.");
  m.def("bake", &bake, py::arg("rig"), py::arg("base"), py::arg("layers") = py::list(), py::arg("default_span") = 0.1,
        py::arg("key_tolerance") = py::none(), py::arg("background") = false, py::arg("check_first") = true, kBakeDoc);
  py::class_<sts_py::SteppedBake>(m, "SteppedBake",
                                  "A bake whose input was accepted and whose frames its caller solves a few at a time.")
      .def_property_readonly("frames", &sts_py::SteppedBake::frames, "How many frames the bake solves (F).")
      .def_property_readonly("solved", &sts_py::SteppedBake::solved, "How many of them are solved (the first ones).")
      .def("solve_next", &sts_py::SteppedBake::solve_next, py::arg("count"),
           "Solves the next `count` frames here (releasing the GIL; those left at the most); returns how many are "
           "solved now. ValueError when a frame cannot be solved.")
      .def("finish", &sts_py::SteppedBake::finish,
           "The frames left solved and the bake finished (the key fit too) on the background thread: a PendingBake, "
           "as bake(background=True) gives, whose result is the same to the bit however the frames were stepped.");
  m.def("bake_in_steps", &bake_in_steps, py::arg("rig"), py::arg("base"), py::arg("layers") = py::list(),
        py::arg("default_span") = 0.1, py::arg("key_tolerance") = py::none(),
        R"(bake()'s input checked (ValueError on bad input) and its stack built, its frames left for the
caller to solve a few at a time (SteppedBake.solve_next: a bake that shows its progress, and may be
stopped between steps), then finished (SteppedBake.finish(): a PendingBake). rig, base, layers,
default_span and key_tolerance as bake().)");
  m.def("line_at", &line_at, py::arg("rig"), py::arg("base"), py::arg("layers") = py::list(), py::arg("t") = 0.0,
        py::arg("s") = py::none(), py::arg("layers_applied") = py::none(), py::arg("frame") = 0,
        py::arg("default_span") = 0.1,
        R"(The motion's line of action at time t, without solving: K by 2 view-plane points through
line parameters s (K increasing values in [0, 1]; None: the body line's joints), as frame `frame`'s
camera sees it, with the first `layers_applied` layers applied (None: all). rig, base, layers and
default_span as bake().)");
  m.def("line_under", &line_under, py::arg("rig"), py::arg("base"), py::arg("layers"), py::arg("layer"),
        py::arg("key"), py::arg("s") = py::none(), py::arg("frame") = 0, py::arg("default_span") = 0.1,
        R"(The line underneath key `key` (its index in its layer's keys) of layer `layer`, at the key's
time as the bake resolves it (also a time from the curve), without solving: K by 2 view-plane points
through s (as line_at), as frame `frame`'s camera sees it, with the layers below it and the keys of
its own layer before it in time applied. What a relative key keeps as its reference (on a fine grid
of s); that key may be given as absolute for this (it is not applied). ValueError when there is no
such key.)");
  m.def("poses_as", &poses_as, py::arg("rig"), py::arg("channels"),
        R"(Each bone's armature-space pose (F, n, 4, 4) at each frame of a bake's channels (F, n, 10), the
line's root's parent posed as the rig says: what Blender's evaluation gives a plain chain keyed with them.)");
  m.def("times_at_curve_points", &times_at_curve_points, py::arg("rig"), py::arg("base"), py::arg("fractions"),
        R"(A curve base: for each of `fractions`, the time t in [0, 1] at which the body's middle passes the point at
that fraction of the followed line's length, as path following times it (twist cans placed at points of the
space-time curve). ValueError for key lines or a fraction outside [0, 1].)");
  m.def("line_joints", &line_joints, py::arg("rest_as"), py::arg("length"), py::arg("common"),
        py::arg("even_joints") = false,
        R"(A body line's joints as the core takes them, from its bones' rest matrices (n, 4, 4, armature space),
lengths and common ancestor's index: ([(bone index, "head" | "tail")] in line order, their parameters s (J,)).)");
  m.def("joint_parameters", &joint_parameters, py::arg("rig"),
        R"(The body line's joints' parameters s along the line (J increasing values from 0 to 1, by the
bones' rest lengths or evenly as the rig's "joints" says): where a bake asks the line of action.)");
  // Tests only: registered when the tests ask for it, never in a user's Blender.
  if (const char* hooks = std::getenv("SPACETIME_SKETCH_TEST_HOOKS"); hooks != nullptr && std::strcmp(hooks, "1") == 0) {
    m.def("_fail_next_solve", &sts_py::fail_next_solve, py::arg("message"),
          "Tests only: the next bake's solve (after its input is checked) raises ValueError(message).");
  }
  bind_key_fit(m);
}
