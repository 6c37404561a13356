// spacetime_sketch_native: the Python face of the core. Arrays in and out are numpy arrays of
// float64; matrices are row-major 4x4 (numpy's layout of Blender's Matrix).
#include "spacetime_sketch/bake.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>
#include <string>
#include <optional>

namespace py = pybind11;

namespace {

using RowMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

sts::Mat4 mat4(const Array& a, const char* /*what*/, py::ssize_t index = -1) {
  const double* base = a.data();
  if (index >= 0) base += index * 16;
  return Eigen::Map<const RowMat4>(base);
}

void require_shape(const Array& a, std::initializer_list<py::ssize_t> shape, const char* what) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t k = 0;
  for (auto dim : shape) {
    if (ok && dim >= 0 && a.shape(k) != dim) ok = false;
    ++k;
  }
  if (!ok) throw std::invalid_argument(std::string(what) + " has the wrong shape");
}

// A C-contiguous array of the given shape holding a copy of data.
py::array_t<double> array(const double* data, std::vector<py::ssize_t> shape) {
  py::array_t<double> out(shape);
  std::copy(data, data + out.size(), out.mutable_data());
  return out;
}

// The chain, armature and per-frame cameras, as every bake takes them.
struct RigArgs {
  sts::ChainRest chain;
  sts::Mat4 world_from_armature;
  std::vector<sts::Camera> cameras;
};

RigArgs rig_args(const Array& rest_as, const Array& length, const std::vector<bool>& inherit_scale,
                 const Array& root_parent_pose_as, const Array& root_parent_rest_as, const Array& world_from_armature,
                 const Array& world_from_camera, bool orthographic, bool even_joints) {
  require_shape(rest_as, {-1, 4, 4}, "rest_as (n by 4 by 4)");
  require_shape(length, {rest_as.shape(0)}, "length (n)");
  require_shape(root_parent_pose_as, {4, 4}, "root_parent_pose_as (4 by 4)");
  require_shape(root_parent_rest_as, {4, 4}, "root_parent_rest_as (4 by 4)");
  require_shape(world_from_armature, {4, 4}, "world_from_armature (4 by 4)");
  require_shape(world_from_camera, {-1, 4, 4}, "world_from_camera (F by 4 by 4)");
  const auto n = rest_as.shape(0);
  if (static_cast<py::ssize_t>(inherit_scale.size()) != n) throw std::invalid_argument("inherit_scale needs one flag per bone");
  RigArgs rig;
  for (py::ssize_t i = 0; i < n; ++i) {
    rig.chain.rest_as.push_back(mat4(rest_as, "rest_as", i));
    rig.chain.length.push_back(length.at(i));
    rig.chain.inherit_scale.push_back(inherit_scale[i] ? sts::InheritScale::kFull : sts::InheritScale::kNone);
  }
  rig.chain.root_parent_pose_as = mat4(root_parent_pose_as, "root_parent_pose_as");
  rig.chain.root_parent_rest_as = mat4(root_parent_rest_as, "root_parent_rest_as");
  rig.chain.even_joints = even_joints;
  rig.world_from_armature = mat4(world_from_armature, "world_from_armature");
  for (py::ssize_t f = 0; f < world_from_camera.shape(0); ++f) {
    sts::Camera camera;
    camera.world_from_camera = mat4(world_from_camera, "world_from_camera", f);
    camera.orthographic = orthographic;
    rig.cameras.push_back(camera);
  }
  return rig;
}

py::dict result_dict(const sts::PathBakeResult& r, py::ssize_t frames, py::ssize_t n) {
  py::dict out;
  out["u"] = array(r.timing.u.data(), {r.timing.u.size()});
  out["timing_source"] = sts::to_string(r.timing.source);
  out["timing_note"] = r.timing.note;
  out["samples_retimed"] = r.timing.samples_retimed;
  out["body_ratio"] = r.body_ratio;
  out["joint_parameters"] = array(r.joint_parameters.data(), {r.joint_parameters.size()});
  out["location"] = array(r.location.data(), {frames, n, 3});
  out["rotation"] = array(r.rotation.data(), {frames, n, 4});
  out["scale"] = array(r.scale.data(), {frames, n, 3});
  out["joints_as"] = array(r.joints_as.data(), {frames, n + 1, 3});
  out["targets_vp"] = array(r.targets_vp.data(), {frames, n + 1, 2});
  out["fallbacks"] = r.fallbacks;
  py::list parts, contacts, cusps, loops;
  for (const sts::TimedPart& p : r.parts) {
    py::dict d;
    d["behavior"] = sts::to_string(p.behavior);
    d["u_begin"] = p.u_begin;
    d["u_end"] = p.u_end;
    d["t_begin"] = p.t_begin;
    d["t_end"] = p.t_end;
    parts.append(d);
  }
  for (const sts::Contact& c : r.contacts) {
    py::dict d;
    d["u"] = c.u;
    d["t"] = c.t;
    d["duration"] = c.duration;
    d["point_vp"] = py::make_tuple(c.point.x(), c.point.y());
    contacts.append(d);
  }
  for (const sts::Cusp& c : r.features.cusps) {
    py::dict d;
    d["u"] = c.u;
    d["turn"] = c.turn;
    d["point_vp"] = py::make_tuple(c.point.x(), c.point.y());
    cusps.append(d);
  }
  for (const sts::Loop& l : r.features.loops) {
    py::dict d;
    d["u_enter"] = l.u_enter;
    d["u_exit"] = l.u_exit;
    d["turning"] = l.turning;
    d["crossing_vp"] = py::make_tuple(l.crossing.x(), l.crossing.y());
    loops.append(d);
  }
  out["parts"] = parts;
  out["contacts"] = contacts;
  out["cusps"] = cusps;
  out["loops"] = loops;
  return out;
}

sts::BehaviorChoice behavior_choice(const std::string& name) {
  if (name == "auto") return sts::BehaviorChoice::kAuto;
  if (name == "path") return sts::BehaviorChoice::kPath;
  if (name == "bounce") return sts::BehaviorChoice::kBounce;
  if (name == "roll") return sts::BehaviorChoice::kRoll;
  throw std::invalid_argument("behavior must be auto, path, bounce or roll, not '" + name + "'");
}

py::dict bake_path_following(const Array& stroke_ws, const std::optional<Array>& delta_time, bool use_pen_timing,
                             const Array& rest_as, const Array& length, const std::vector<bool>& inherit_scale,
                             const Array& root_parent_pose_as, const Array& root_parent_rest_as,
                             const Array& world_from_armature, const Array& world_from_camera, bool orthographic,
                             double stretch_exaggeration, double max_stretch, const std::string& behavior,
                             bool arc_length, bool even_joints) {
  require_shape(stroke_ws, {-1, 3}, "stroke_ws (N by 3)");
  RigArgs rig = rig_args(rest_as, length, inherit_scale, root_parent_pose_as, root_parent_rest_as,
                         world_from_armature, world_from_camera, orthographic, even_joints);
  sts::PathBakeInput in;
  in.stroke_ws = Eigen::Map<const sts::Points3>(stroke_ws.data(), stroke_ws.shape(0), 3);
  if (delta_time) {
    require_shape(*delta_time, {stroke_ws.shape(0)}, "delta_time (N)");
    in.delta_time = Eigen::Map<const Eigen::VectorXd>(delta_time->data(), delta_time->shape(0));
  }
  in.use_pen_timing = use_pen_timing;
  in.use_arc_length = arc_length;
  in.stretch.exaggeration = stretch_exaggeration;
  in.stretch.max_stretch = max_stretch;
  in.behavior = behavior_choice(behavior);
  in.chain = std::move(rig.chain);
  in.world_from_armature = rig.world_from_armature;
  in.cameras = std::move(rig.cameras);
  sts::PathBakeResult r;
  {
    py::gil_scoped_release release;
    r = sts::bake_path_following(in);
  }
  return result_dict(r, static_cast<py::ssize_t>(in.cameras.size()), rest_as.shape(0));
}

py::dict bake_keyframed(const std::vector<Array>& keys_ws, const Array& key_t, const Array& key_world_from_camera,
                        const Array& rest_as, const Array& length, const std::vector<bool>& inherit_scale,
                        const Array& root_parent_pose_as, const Array& root_parent_rest_as,
                        const Array& world_from_armature, const Array& world_from_camera, bool orthographic,
                        bool even_joints) {
  const auto k = static_cast<py::ssize_t>(keys_ws.size());
  require_shape(key_t, {k}, "key_t (K)");
  require_shape(key_world_from_camera, {k, 4, 4}, "key_world_from_camera (K by 4 by 4)");
  RigArgs rig = rig_args(rest_as, length, inherit_scale, root_parent_pose_as, root_parent_rest_as,
                         world_from_armature, world_from_camera, orthographic, even_joints);
  sts::KeyedBakeInput in;
  for (py::ssize_t j = 0; j < k; ++j) {
    require_shape(keys_ws[j], {-1, 3}, "each key line (N by 3)");
    sts::KeyLineWs key;
    key.t = key_t.at(j);
    key.points_ws = Eigen::Map<const sts::Points3>(keys_ws[j].data(), keys_ws[j].shape(0), 3);
    key.camera.world_from_camera = mat4(key_world_from_camera, "key_world_from_camera", j);
    key.camera.orthographic = orthographic;
    in.keys.push_back(std::move(key));
  }
  in.chain = std::move(rig.chain);
  in.world_from_armature = rig.world_from_armature;
  in.cameras = std::move(rig.cameras);
  sts::PathBakeResult r;
  {
    py::gil_scoped_release release;
    r = sts::bake_keyframed(in);
  }
  return result_dict(r, static_cast<py::ssize_t>(in.cameras.size()), rest_as.shape(0));
}

py::tuple clean_timing(const Array& points, const std::optional<Array>& delta_time) {
  if (points.ndim() != 2) throw std::invalid_argument("points must be N by D");
  Eigen::MatrixXd p = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      points.data(), points.shape(0), points.shape(1));
  Eigen::VectorXd dt;
  if (delta_time) dt = Eigen::Map<const Eigen::VectorXd>(delta_time->data(), delta_time->size());
  const sts::TimingResult r = sts::clean_timing(p, dt);
  return py::make_tuple(array(r.u.data(), {r.u.size()}), sts::to_string(r.source), r.note, r.samples_retimed);
}

}  // namespace

void bind_key_fit(py::module_& m);  // key_fit_binding.cpp

PYBIND11_MODULE(spacetime_sketch_native, m) {
  m.doc() = "Space-Time Sketch core: dynamic lines of action from strokes, matched to bone chains.";
  m.attr("__version__") = STS_VERSION;
  m.def("clean_timing", &clean_timing, py::arg("points"), py::arg("delta_time") = py::none(),
        R"(Parameter u in [0, 1] of each stroke sample, from the pen's timing when it is usable.

Returns (u, source, note, samples_retimed); source is "pen" or "index".)");
  m.def("bake_path_following", &bake_path_following, py::arg("stroke_ws"), py::arg("delta_time"),
        py::arg("use_pen_timing"), py::arg("rest_as"), py::arg("length"), py::arg("inherit_scale"),
        py::arg("root_parent_pose_as"), py::arg("root_parent_rest_as"), py::arg("world_from_armature"),
        py::arg("world_from_camera"), py::arg("orthographic"), py::arg("stretch_exaggeration") = 1.0,
        py::arg("max_stretch") = std::numeric_limits<double>::infinity(), py::arg("behavior") = "auto",
        py::arg("arc_length") = false, py::arg("even_joints") = false,
        R"(One stroke read as a space-time curve, matched to a chain of bones at every frame.

stroke_ws: N by 3 world-space samples; delta_time: N pen times or None.
rest_as: n by 4 by 4 bone rest matrices (Bone.matrix_local), root first; length: n bone lengths;
inherit_scale: n flags, True where the bone inherits its parent's scale (Blender's FULL), False for NONE.
root_parent_pose_as / root_parent_rest_as: the root's parent pose and rest matrices (identity if none).
world_from_armature: the armature object's matrix_world; world_from_camera: F by 4 by 4, one per frame.
Returns a dict: location (F, n, 3), rotation (F, n, 4; w x y z), scale (F, n, 3) local channels;
joints_as (F, n+1, 3) solved joints in armature space; targets_vp (F, n+1, 2); u; body_ratio;
joint_parameters; timing_source; timing_note; samples_retimed; fallbacks.
stretch_exaggeration: 1 as drawn, 0 rigid (no squash or stretch), above 1 exaggerated;
max_stretch: stretch ratios clamped to [1/max_stretch, max_stretch];
behavior: "auto" (path following, bouncing at cusps, rolling through loops, part by part), or
"path", "bounce", "roll" forced; arc_length: parameterise the stroke by arc length (uniform
stretch) instead of its timing; even_joints: joints evenly along the line instead of by rest length. The result also holds parts (behavior, u and t ranges), contacts
(u, t, duration, point_vp), cusps and loops found in the stroke.
Raises ValueError with a one-line reason on bad input.)");
  m.def("bake_keyframed", &bake_keyframed, py::arg("keys_ws"), py::arg("key_t"), py::arg("key_world_from_camera"),
        py::arg("rest_as"), py::arg("length"), py::arg("inherit_scale"), py::arg("root_parent_pose_as"),
        py::arg("root_parent_rest_as"), py::arg("world_from_armature"), py::arg("world_from_camera"),
        py::arg("orthographic"), py::arg("even_joints") = false,
        R"(Keyframed lines of action (one line per key) matched to a chain of bones at every frame.

keys_ws: K arrays (N_k by 3) of world-space key lines; key_t: K strictly increasing key times
((frame - first) / (last - first)); key_world_from_camera: K by 4 by 4, the camera at each key's frame.
Other arguments and the result as bake_path_following (no timing or body ratio).
Raises ValueError with a one-line reason on bad input.)");
  bind_key_fit(m);
}
