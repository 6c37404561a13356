#include "convert.hpp"

#include "buffer_pool.hpp"

#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>

namespace sts_py {

namespace {

using RowMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

void require_shape(const Array& a, std::initializer_list<py::ssize_t> shape, const std::string& what) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t k = 0;
  for (auto dim : shape) {
    if (ok && dim >= 0 && a.shape(k) != dim) ok = false;
    ++k;
  }
  if (!ok) throw std::invalid_argument(what + " has the wrong shape");
}

sts::Mat4 mat4(const Array& a, py::ssize_t index = -1) {
  const double* base = a.data();
  if (index >= 0) base += index * 16;
  return Eigen::Map<const RowMat4>(base);
}

// The fields of one dict of the input: each read once, by name; a key left unread is refused.
class Fields {
 public:
  Fields(const py::dict& d, std::string what) : d_(d), what_(std::move(what)) {}

  bool has(const char* key) {
    seen_.insert(key);
    return d_.contains(key) && !d_[key].is_none();
  }
  py::object get(const char* key) {
    if (!has(key)) throw std::invalid_argument(what_ + " needs '" + key + "'");
    return d_[key];
  }
  template <typename T>
  T value(const char* key) {
    try {
      return get(key).cast<T>();
    } catch (const py::cast_error&) {
      throw std::invalid_argument(what_ + "'s '" + key + "' has the wrong type");
    }
  }
  template <typename T>
  T value_or(const char* key, T fallback) {
    return has(key) ? value<T>(key) : fallback;
  }
  Array array(const char* key, std::initializer_list<py::ssize_t> shape) {
    Array a = Array::ensure(get(key));
    if (!a) throw std::invalid_argument(what_ + "'s '" + key + "' is not an array of numbers");
    require_shape(a, shape, what_ + "'s '" + key + "'");
    return a;
  }
  // Every key must have been read.
  void done() const {
    for (const auto& item : d_) {
      const auto key = py::str(item.first).cast<std::string>();
      if (!seen_.count(key)) throw std::invalid_argument(what_ + " has an unknown key '" + key + "'");
    }
  }
  const std::string& what() const { return what_; }

 private:
  const py::dict& d_;
  std::string what_;
  std::set<std::string> seen_;
};

sts::InheritScale inherit_scale_mode(const py::handle& item) {
  if (py::isinstance<py::bool_>(item)) return item.cast<bool>() ? sts::InheritScale::kFull : sts::InheritScale::kNone;
  const auto name = item.cast<std::string>();
  if (name == "FULL") return sts::InheritScale::kFull;
  if (name == "FIX_SHEAR") return sts::InheritScale::kFixShear;
  if (name == "AVERAGE") return sts::InheritScale::kAverage;
  if (name == "ALIGNED") return sts::InheritScale::kAligned;
  if (name == "NONE") return sts::InheritScale::kNone;
  if (name == "NONE_LEGACY") return sts::InheritScale::kNoneLegacy;
  throw std::invalid_argument("inherit_scale must be FULL, FIX_SHEAR, AVERAGE, ALIGNED, NONE or NONE_LEGACY, not '" +
                              name + "'");
}

template <typename E>
E choice(const std::string& name, const char* what, std::initializer_list<std::pair<const char*, E>> options) {
  std::string names;
  for (const auto& [word, value] : options) {
    if (name == word) return value;
    names += (names.empty() ? "" : ", ") + std::string(word);
  }
  throw std::invalid_argument(std::string(what) + " must be one of " + names + ", not '" + name + "'");
}

std::vector<bool> flags(Fields& f, const char* key, py::ssize_t n) {
  if (!f.has(key)) return {};
  const auto given = f.value<std::vector<bool>>(key);
  if (static_cast<py::ssize_t>(given.size()) != n) throw std::invalid_argument(std::string(key) + " needs one flag per bone");
  return given;
}

std::vector<sts::Camera> cameras(const Array& world_from_camera, bool orthographic) {
  std::vector<sts::Camera> out;
  for (py::ssize_t f = 0; f < world_from_camera.shape(0); ++f) {
    sts::Camera camera;
    camera.world_from_camera = mat4(world_from_camera, f);
    camera.orthographic = orthographic;
    out.push_back(camera);
  }
  return out;
}

sts::Rig rig_of(const py::dict& d) {
  Fields f(d, "the rig");
  const Array rest_as = f.array("rest_as", {-1, 4, 4});
  const auto n = rest_as.shape(0);
  const Array length = f.array("length", {n});
  const py::sequence inherit_scale = f.get("inherit_scale");
  if (static_cast<py::ssize_t>(py::len(inherit_scale)) != n) throw std::invalid_argument("inherit_scale needs one entry per bone");
  sts::Rig rig;
  sts::ChainRest& chain = rig.chain;
  for (py::ssize_t i = 0; i < n; ++i) {
    chain.rest_as.push_back(mat4(rest_as, i));
    chain.length.push_back(length.at(i));
    chain.inherit_scale.push_back(inherit_scale_mode(inherit_scale[static_cast<size_t>(i)]));
  }
  chain.inherit_rotation = flags(f, "inherit_rotation", n);
  chain.local_location = flags(f, "local_location", n);
  chain.connected = flags(f, "connected", n);
  chain.common = f.value_or<int>("common", 0);
  std::vector<sts::Mat4> parent_per_frame;
  if (f.has("root_parent_pose_as")) {
    const Array parent = Array::ensure(f.get("root_parent_pose_as"));
    if (parent && parent.ndim() == 3) {  // a moving parent: F by 4 by 4
      require_shape(parent, {-1, 4, 4}, "root_parent_pose_as (4 by 4, or F by 4 by 4)");
      for (py::ssize_t k = 0; k < parent.shape(0); ++k) parent_per_frame.push_back(mat4(parent, k));
      chain.root_parent_pose_as = parent_per_frame.front();
    } else {
      chain.root_parent_pose_as = mat4(f.array("root_parent_pose_as", {4, 4}));
    }
  }
  chain.root_parent_rest_as = f.has("root_parent_rest_as") ? mat4(f.array("root_parent_rest_as", {4, 4})) : sts::Mat4::Identity();
  chain.even_joints =
      choice<bool>(f.value_or<std::string>("joints", "length"), "joints", {{"length", false}, {"even", true}});
  chain.bone_stretch = choice<sts::BoneStretch>(
      f.value_or<std::string>("bone_stretch", "stretch"), "bone_stretch",
      {{"stretch", sts::BoneStretch::kStretch}, {"volume", sts::BoneStretch::kVolume}, {"rigid", sts::BoneStretch::kRigid}});
  const Array world_from_camera = f.array("world_from_camera", {-1, 4, 4});
  rig.cameras = cameras(world_from_camera, f.value<bool>("orthographic"));
  rig.root_parent_pose_per_frame = std::move(parent_per_frame);
  const Array world_from_armature = Array::ensure(f.get("world_from_armature"));
  if (world_from_armature && world_from_armature.ndim() == 2) {
    require_shape(world_from_armature, {4, 4}, "world_from_armature (4 by 4, or F by 4 by 4)");
    rig.world_from_armature = mat4(world_from_armature);
  } else {
    require_shape(world_from_armature, {world_from_camera.shape(0), 4, 4}, "world_from_armature (4 by 4, or F by 4 by 4)");
    for (py::ssize_t k = 0; k < world_from_armature.shape(0); ++k) {
      rig.world_from_armature_per_frame.push_back(mat4(world_from_armature, k));
    }
  }
  f.done();
  return rig;
}

sts::Points3 points3(Fields& f, const char* key) {
  const Array a = f.array(key, {-1, 3});
  return Eigen::Map<const sts::Points3>(a.data(), a.shape(0), 3);
}

std::variant<sts::CurveBase, sts::KeyLinesBase> base_of(const py::dict& d, bool orthographic) {
  Fields f(d, "the base");
  const auto kind = f.value<std::string>("kind");
  if (kind == "curve") {
    sts::CurveBase curve;
    curve.stroke_ws = points3(f, "stroke_ws");
    if (f.has("delta_time")) {
      const Array dt = f.array("delta_time", {curve.stroke_ws.rows()});
      curve.delta_time = Eigen::Map<const Eigen::VectorXd>(dt.data(), dt.shape(0));
    }
    curve.timing = choice<sts::TimingChoice>(
        f.value_or<std::string>("timing", "pen"), "timing",
        {{"pen", sts::TimingChoice::kPen}, {"index", sts::TimingChoice::kIndex}, {"arc", sts::TimingChoice::kArcLength}});
    curve.stretch.exaggeration = f.value_or<double>("stretch", 1.0);
    curve.stretch.max_stretch = f.value_or<double>("max_stretch", std::numeric_limits<double>::infinity());
    curve.behavior = choice<sts::BehaviorChoice>(f.value_or<std::string>("behavior", "auto"), "behavior",
                                                 {{"auto", sts::BehaviorChoice::kAuto},
                                                  {"path", sts::BehaviorChoice::kPath},
                                                  {"bounce", sts::BehaviorChoice::kBounce},
                                                  {"roll", sts::BehaviorChoice::kRoll}});
    curve.trail_behind = f.value_or<double>("trail_behind", 0.0);
    f.done();
    return curve;
  }
  if (kind == "key_lines") {
    const py::sequence lines = f.get("lines_ws");
    const auto k = static_cast<py::ssize_t>(py::len(lines));
    const Array t = f.array("t", {k});
    const Array world_from_camera = f.array("world_from_camera", {k, 4, 4});
    sts::KeyLinesBase keyed;
    keyed.period = f.value_or<double>("period", 0.0);
    keyed.carried = f.value_or<bool>("carried", false);
    f.done();
    for (py::ssize_t j = 0; j < k; ++j) {
      const Array line = Array::ensure(lines[static_cast<size_t>(j)]);
      if (!line) throw std::invalid_argument("each key line must be an array of numbers");
      require_shape(line, {-1, 3}, "each key line (N by 3)");
      sts::KeyLineWs key;
      key.t = t.at(j);
      key.points_ws = Eigen::Map<const sts::Points3>(line.data(), line.shape(0), 3);
      key.camera.world_from_camera = mat4(world_from_camera, j);
      key.camera.orthographic = orthographic;
      keyed.keys.push_back(std::move(key));
    }
    return keyed;
  }
  throw std::invalid_argument("the base's kind must be 'curve' or 'key_lines', not '" + kind + "'");
}

sts::SketchedKey sketched_key(const py::dict& d, const std::string& what, bool orthographic) {
  Fields f(d, what);
  sts::SketchedKey key;
  key.time = choice<sts::SketchedKey::Time>(
      f.value_or<std::string>("time", "given"), "a key's time",
      {{"given", sts::SketchedKey::Time::kGiven}, {"curve", sts::SketchedKey::Time::kNearestOnCurve}});
  key.t = key.time == sts::SketchedKey::Time::kGiven ? f.value<double>("t") : f.value_or<double>("t", 0.0);
  key.points_ws = points3(f, "points_ws");
  key.camera.world_from_camera = mat4(f.array("world_from_camera", {4, 4}));
  key.camera.orthographic = orthographic;
  key.before = f.value_or<double>("before", sts::SketchedKey::kNeighbour);
  key.after = f.value_or<double>("after", sts::SketchedKey::kNeighbour);
  key.relative = f.value_or<bool>("relative", false);
  if (f.has("reference_vp")) {
    const Array reference = f.array("reference_vp", {-1, 2});
    const Array s = f.array("reference_s", {reference.shape(0)});
    key.reference_vp = Eigen::Map<const sts::Points2>(reference.data(), reference.shape(0), 2);
    key.reference_s = Eigen::Map<const Eigen::VectorXd>(s.data(), s.shape(0));
  } else {
    f.has("reference_s");  // None with no reference
  }
  f.done();
  return key;
}

sts::WaveLayer wave_layer(Fields& f, bool orthographic) {
  sts::WaveLayer wave;
  wave.points_ws = points3(f, "points_ws");
  wave.camera.world_from_camera = mat4(f.array("world_from_camera", {4, 4}));
  wave.camera.orthographic = orthographic;
  wave.cycles = f.value_or<double>("cycles", 1.0);
  wave.travel = choice<sts::WaveDloa::Travel>(
      f.value_or<std::string>("travel", "head_to_tail"), "a wave's travel",
      {{"head_to_tail", sts::WaveDloa::Travel::kHeadToTail}, {"tail_to_head", sts::WaveDloa::Travel::kTailToHead}});
  wave.amplitude = f.value_or<double>("amplitude", 1.0);
  if (f.has("influence")) {
    const Array in = f.array("influence", {4});  // start, peak, hold, end (time units; +-inf allowed)
    wave.influence = sts::Influence{in.at(0), in.at(1), in.at(3), in.at(2)};
  }
  f.done();
  return wave;
}

sts::TwistLayer twist_layer(Fields& f) {
  const Array cans = f.array("cans", {-1, 3});  // s, t, angle (radians), one row per can
  f.done();
  sts::TwistLayer twist;
  for (py::ssize_t k = 0; k < cans.shape(0); ++k) twist.cans.push_back({cans.at(k, 0), cans.at(k, 1), cans.at(k, 2)});
  return twist;
}

sts::Layer layer_of(const py::dict& d, size_t index, bool orthographic) {
  const std::string what = "layer " + std::to_string(index + 1);
  Fields f(d, what);
  const auto kind = f.value<std::string>("kind");
  if (kind == "wave") return wave_layer(f, orthographic);
  if (kind == "twist") return twist_layer(f);
  if (kind != "sketch") {
    throw std::invalid_argument(what + "'s kind must be 'sketch', 'wave' or 'twist', not '" + kind + "'");
  }
  sts::SketchLayer layer;
  const py::sequence keys = f.get("keys");
  f.done();
  for (size_t k = 0; k < py::len(keys); ++k) {
    layer.keys.push_back(sketched_key(keys[k].cast<py::dict>(), "key " + std::to_string(k + 1) + " of " + what,
                                      orthographic));
  }
  return layer;
}

}  // namespace

py::array_t<double> array(const double* data, std::vector<py::ssize_t> shape) {
  py::array_t<double> out(shape);
  std::copy(data, data + out.size(), out.mutable_data());
  return out;
}

sts::Rig rig_input(const py::dict& rig) { return rig_of(rig); }

sts::BakeInput bake_input(const py::dict& rig, const py::dict& base, const py::sequence& layers, double default_span) {
  sts::BakeInput in;
  in.rig = rig_of(rig);
  const bool orthographic = !in.rig.cameras.empty() && in.rig.cameras[0].orthographic;
  in.base = base_of(base, orthographic);
  for (size_t l = 0; l < py::len(layers); ++l) in.layers.push_back(layer_of(layers[l].cast<py::dict>(), l, orthographic));
  in.default_span = default_span;
  return in;
}

sts::BakeResult pooled_storage(const sts::ChainRest& chain, Eigen::Index frames) {
  sts::BakeResult storage;
  Eigen::Index joints = 0;
  try {
    joints = static_cast<Eigen::Index>(chain.joint_refs().size());
  } catch (const std::exception&) {  // an unusable line: the bake says why
    return storage;
  }
  BufferPool& pool = BufferPool::get();
  auto fill = [&](ResultMatrix* m, Eigen::Index cols) {
    ResultMatrix kept = pool.take(frames * cols);
    if (kept.size() == frames * cols) {
      *m = std::move(kept);
      m->resize(frames, cols);  // same size: the memory stays
    }
  };
  fill(&storage.channels, 10 * chain.bone_count());
  fill(&storage.joints_as, 3 * joints);
  fill(&storage.targets_vp, 2 * joints);
  return storage;
}

void result_dict(py::dict& out, sts::BakeResult&& r, const sts::ChainRest& chain, py::ssize_t frames) {
  const py::ssize_t n = chain.bone_count();
  const std::vector<sts::ChainRest::JointRef> refs = chain.joint_refs();
  const auto joints = static_cast<py::ssize_t>(refs.size());
  out["u"] = array(r.timing.u.data(), {r.timing.u.size()});
  out["timing_source"] = sts::to_string(r.timing.source);
  out["timing_note"] = r.timing.note;
  out["timing_notice"] = r.timing.notice;  // "" unless timed otherwise than asked (bursts: arc length)
  out["samples_retimed"] = r.timing.samples_retimed;
  out["duration"] = r.timing.duration;
  out["body_ratio"] = r.body_ratio;
  out["joint_parameters"] = array(r.joint_parameters.data(), {r.joint_parameters.size()});
  // One (F, n, 10) array, and views of it per channel group (no copies).
  const py::array_t<double> channels = adopt(std::move(r.channels), {frames, n, 10});
  out["channels"] = channels;
  out["rotation"] = channels[py::make_tuple(py::ellipsis(), py::slice(0, 4, 1))];
  out["scale"] = channels[py::make_tuple(py::ellipsis(), py::slice(4, 7, 1))];
  out["location"] = channels[py::make_tuple(py::ellipsis(), py::slice(7, 10, 1))];
  out["joints_as"] = adopt(std::move(r.joints_as), {frames, joints, 3});
  out["targets_vp"] = adopt(std::move(r.targets_vp), {frames, joints, 2});
  py::list joint_bones;
  for (const auto& ref : refs) joint_bones.append(py::make_tuple(ref.bone, ref.tail ? "tail" : "head"));
  out["joint_bones"] = joint_bones;
  out["fallbacks"] = r.fallbacks;
  out["out_of_reach"] = r.out_of_reach;
  py::list parts, contacts, cusps, loops, layer_keys;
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
  for (const std::vector<sts::ResolvedKey>& layer : r.layer_keys) {
    py::list keys;
    for (const sts::ResolvedKey& k : layer) {
      py::dict d;
      d["t"] = k.t;
      d["start"] = k.start;
      d["end"] = k.end;
      d["replaces_key_line"] = k.replaces_key_line;
      d["reversed"] = k.reversed;
      keys.append(d);
    }
    layer_keys.append(keys);
  }
  out["parts"] = parts;
  out["contacts"] = contacts;
  out["cusps"] = cusps;
  out["loops"] = loops;
  out["layer_keys"] = layer_keys;
  // The line followed (first view): N x 2 view-plane points and their u.
  out["line_vp"] = array(r.line_vp.points().data(), {r.line_vp.size(), py::ssize_t(2)});
  out["line_u"] = array(r.line_vp.parameters().data(), {r.line_vp.size()});
  out["line_corners"] = r.line_corners;
}

sts::SparseBakeKeys fit_sparse_keys(const sts::BakeResult& r, const sts::Rig& rig, double tolerance) {
  const auto frames = static_cast<int>(rig.cameras.size());
  std::vector<int> forced;
  auto frame_of = [&](double t) { return std::clamp(static_cast<int>(std::lround(t * (frames - 1))), 0, frames - 1); };
  for (const sts::Contact& c : r.contacts) forced.push_back(frame_of(c.t));
  for (const sts::TimedPart& p : r.parts) {
    forced.push_back(frame_of(p.t_begin));
    forced.push_back(frame_of(p.t_end));
  }
  // An over-sketched key's frame is a key: there the body lies exactly on what was drawn.
  for (const auto& layer : r.layer_keys) {
    for (const sts::ResolvedKey& k : layer) forced.push_back(frame_of(k.t));
  }
  return sts::fit_bake_keys(r, rig, tolerance, forced);
}

void add_sparse_keys(py::dict& out, sts::SparseBakeKeys&& keys, const sts::ChainRest& chain, double tolerance) {
  const auto k = static_cast<py::ssize_t>(keys.fit.keys.frames.size());
  const py::ssize_t n = chain.bone_count();
  py::dict sparse;
  py::array_t<int> key_frames(k);
  std::copy(keys.fit.keys.frames.begin(), keys.fit.keys.frames.end(), key_frames.mutable_data());
  sparse["frames"] = key_frames;
  sparse["left_frame"] = array(keys.handles.left_frame.data(), {k});
  sparse["right_frame"] = array(keys.handles.right_frame.data(), {k});
  // Per field, one (K, n, 10) array laid out as the dense channels, and per group views of it.
  auto block = [&](sts::Channels& m) { return adopt(std::move(m), {k, n, 10}); };
  const std::pair<const char*, py::array_t<double>> fields[] = {{"value", block(keys.fit.keys.value)},
                                                                {"left_value", block(keys.handles.left_value)},
                                                                {"right_value", block(keys.handles.right_value)}};
  py::dict all;
  for (const auto& [field, a] : fields) all[field] = a;
  sparse["channels"] = all;
  const std::pair<const char*, std::pair<int, int>> groups[] = {{"rotation", {0, 4}}, {"scale", {4, 7}}, {"location", {7, 10}}};
  for (const auto& [name, range] : groups) {
    py::dict g;
    for (const auto& [field, a] : fields) g[field] = a[py::make_tuple(py::ellipsis(), py::slice(range.first, range.second, 1))];
    sparse[name] = g;
  }
  sparse["max_error"] = keys.fit.max_error;
  sparse["tolerance"] = tolerance;
  out["sparse"] = sparse;
}

}  // namespace sts_py
