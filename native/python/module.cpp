// spacetime_sketch_native: the Python face of the core. Arrays in and out are numpy arrays of
// float64; matrices are row-major 4x4 (numpy's layout of Blender's Matrix).
#include "spacetime_sketch/bake.hpp"
#include "spacetime_sketch/parallel.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <optional>
#include <thread>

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

// The body line, armature and per-frame cameras, as every bake takes them.
struct RigArgs {
  sts::ChainRest chain;
  sts::Mat4 world_from_armature = sts::Mat4::Identity();
  std::vector<sts::Mat4> world_from_armature_per_frame;
  std::vector<sts::Camera> cameras;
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

sts::BoneStretch bone_stretch_mode(const std::string& name) {
  if (name == "stretch") return sts::BoneStretch::kStretch;
  if (name == "volume") return sts::BoneStretch::kVolume;
  if (name == "rigid") return sts::BoneStretch::kRigid;
  throw std::invalid_argument("bone_stretch must be stretch, volume or rigid, not '" + name + "'");
}

std::vector<bool> flags(const std::optional<std::vector<bool>>& given, py::ssize_t n, const char* what) {
  if (!given) return {};
  if (static_cast<py::ssize_t>(given->size()) != n) throw std::invalid_argument(std::string(what) + " needs one flag per bone");
  return *given;
}

RigArgs rig_args(const Array& rest_as, const Array& length, const py::sequence& inherit_scale,
                 const std::optional<std::vector<bool>>& inherit_rotation,
                 const std::optional<std::vector<bool>>& local_location,
                 const std::optional<std::vector<bool>>& connected, int common, const Array& root_parent_pose_as,
                 const Array& root_parent_rest_as, const Array& world_from_armature, const Array& world_from_camera,
                 bool orthographic, bool even_joints, const std::string& bone_stretch) {
  require_shape(rest_as, {-1, 4, 4}, "rest_as (n by 4 by 4)");
  require_shape(length, {rest_as.shape(0)}, "length (n)");
  require_shape(root_parent_pose_as, {4, 4}, "root_parent_pose_as (4 by 4)");
  require_shape(root_parent_rest_as, {4, 4}, "root_parent_rest_as (4 by 4)");
  require_shape(world_from_camera, {-1, 4, 4}, "world_from_camera (F by 4 by 4)");
  const auto n = rest_as.shape(0);
  if (static_cast<py::ssize_t>(py::len(inherit_scale)) != n) throw std::invalid_argument("inherit_scale needs one entry per bone");
  RigArgs rig;
  for (py::ssize_t i = 0; i < n; ++i) {
    rig.chain.rest_as.push_back(mat4(rest_as, "rest_as", i));
    rig.chain.length.push_back(length.at(i));
    rig.chain.inherit_scale.push_back(inherit_scale_mode(inherit_scale[static_cast<size_t>(i)]));
  }
  rig.chain.inherit_rotation = flags(inherit_rotation, n, "inherit_rotation");
  rig.chain.local_location = flags(local_location, n, "local_location");
  rig.chain.connected = flags(connected, n, "connected");
  rig.chain.common = common;
  rig.chain.root_parent_pose_as = mat4(root_parent_pose_as, "root_parent_pose_as");
  rig.chain.root_parent_rest_as = mat4(root_parent_rest_as, "root_parent_rest_as");
  rig.chain.even_joints = even_joints;
  rig.chain.bone_stretch = bone_stretch_mode(bone_stretch);
  if (world_from_armature.ndim() == 2) {
    require_shape(world_from_armature, {4, 4}, "world_from_armature (4 by 4, or F by 4 by 4)");
    rig.world_from_armature = mat4(world_from_armature, "world_from_armature");
  } else {
    require_shape(world_from_armature, {world_from_camera.shape(0), 4, 4}, "world_from_armature (4 by 4, or F by 4 by 4)");
    for (py::ssize_t f = 0; f < world_from_armature.shape(0); ++f) {
      rig.world_from_armature_per_frame.push_back(mat4(world_from_armature, "world_from_armature", f));
    }
  }
  for (py::ssize_t f = 0; f < world_from_camera.shape(0); ++f) {
    sts::Camera camera;
    camera.world_from_camera = mat4(world_from_camera, "world_from_camera", f);
    camera.orthographic = orthographic;
    rig.cameras.push_back(camera);
  }
  return rig;
}

using ResultMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Result buffers given back when their numpy arrays die, for the next bake to write into: a
// repeated bake (the panel's Bake pressed again, a pipeline baking shot after shot) then touches no
// fresh memory, which costs more than the solve in a virtual machine (each first touch of a page
// faults). Holds at most kMostBytes, newest first; never destroyed (arrays may die at exit).
class BufferPool {
 public:
  static BufferPool& get() {
    static BufferPool* pool = new BufferPool();
    return *pool;
  }
  // A buffer of exactly `size` doubles, or an empty matrix when none is kept.
  ResultMatrix take(Eigen::Index size) {
    const std::lock_guard lock(mutex_);
    for (auto it = kept_.begin(); it != kept_.end(); ++it) {
      if (it->size() == size) {
        ResultMatrix m = std::move(*it);
        bytes_ -= static_cast<size_t>(size) * sizeof(double);
        kept_.erase(it);
        return m;
      }
    }
    return {};
  }
  void give(ResultMatrix&& m) {
    const size_t bytes = static_cast<size_t>(m.size()) * sizeof(double);
    if (bytes == 0 || bytes > kMostBytes / 4) return;  // freed (m goes out of scope)
    const std::lock_guard lock(mutex_);
    kept_.insert(kept_.begin(), std::move(m));
    bytes_ += bytes;
    while (bytes_ > kMostBytes) {
      bytes_ -= static_cast<size_t>(kept_.back().size()) * sizeof(double);
      kept_.pop_back();
    }
  }

 private:
  static constexpr size_t kMostBytes = size_t(32) << 20;
  std::mutex mutex_;
  std::vector<ResultMatrix> kept_;
  size_t bytes_ = 0;
};

// A numpy array that takes over a result matrix's buffer (no copy), and gives it to the pool when
// the array dies.
py::array_t<double> adopt(ResultMatrix&& m, std::vector<py::ssize_t> shape) {
  auto* heap = new ResultMatrix(std::move(m));
  py::capsule owner(heap, [](void* p) {
    auto* matrix = static_cast<ResultMatrix*>(p);
    BufferPool::get().give(std::move(*matrix));
    delete matrix;
  });
  return py::array_t<double>(shape, heap->data(), owner);
}

// A spent result whose per-frame matrices come from the pool, sized for a bake of `frames` frames
// of this body line (see sts::bake_path_following's storage).
sts::PathBakeResult pooled_storage(const sts::ChainRest& chain, Eigen::Index frames) {
  sts::PathBakeResult storage;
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

// Fills out with a bake's result; r's per-frame matrices move into the arrays.
void result_dict(py::dict& out, sts::PathBakeResult&& r, const sts::ChainRest& chain, py::ssize_t frames) {
  const py::ssize_t n = chain.bone_count();
  const std::vector<sts::ChainRest::JointRef> refs = chain.joint_refs();
  const auto joints = static_cast<py::ssize_t>(refs.size());
  out["u"] = array(r.timing.u.data(), {r.timing.u.size()});
  out["timing_source"] = sts::to_string(r.timing.source);
  out["timing_note"] = r.timing.note;
  out["samples_retimed"] = r.timing.samples_retimed;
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
  // The line followed (first view): N x 2 view-plane points and their u.
  out["line_vp"] = array(r.line_vp.points().data(), {r.line_vp.size(), py::ssize_t(2)});
  out["line_u"] = array(r.line_vp.parameters().data(), {r.line_vp.size()});
  out["line_corners"] = r.line_corners;
}

sts::BehaviorChoice behavior_choice(const std::string& name) {
  if (name == "auto") return sts::BehaviorChoice::kAuto;
  if (name == "path") return sts::BehaviorChoice::kPath;
  if (name == "bounce") return sts::BehaviorChoice::kBounce;
  if (name == "roll") return sts::BehaviorChoice::kRoll;
  throw std::invalid_argument("behavior must be auto, path, bounce or roll, not '" + name + "'");
}

// Sparse keys for a bake (fit_bake_keys), with contacts and part boundaries as forced key frames.
// Needs no Python (runs without the GIL).
sts::SparseBakeKeys fit_sparse_keys(const sts::PathBakeResult& r, const sts::ChainRest& chain,
                                    const sts::Mat4& world_from_armature, const std::vector<sts::Mat4>& per_frame,
                                    const std::vector<sts::Camera>& cameras, double tolerance) {
  const auto frames = static_cast<int>(cameras.size());
  std::vector<int> forced;
  auto frame_of = [&](double t) { return std::clamp(static_cast<int>(std::lround(t * (frames - 1))), 0, frames - 1); };
  for (const sts::Contact& c : r.contacts) forced.push_back(frame_of(c.t));
  for (const sts::TimedPart& p : r.parts) {
    forced.push_back(frame_of(p.t_begin));
    forced.push_back(frame_of(p.t_end));
  }
  return sts::fit_bake_keys(r, chain, world_from_armature, per_frame, cameras, tolerance, forced);
}

// Sparse keys added to a result dict as "sparse": key frame indices, and per channel group
// (rotation, scale, location) the values and the ALIGNED handles.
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

// Tests only (_fail_next_solve): the next bake's solve fails with this message, as a solve that
// fails after its input was accepted would.
std::mutex fail_next_mutex;
std::optional<std::string> fail_next;

// What a bake's solve gives: the dense result, and the sparse keys when asked for.
struct Solved {
  sts::PathBakeResult result;
  std::optional<sts::SparseBakeKeys> keys;
};

// Solves a prepared bake (sts::PathBake or sts::KeyedBake) and fits its sparse keys: no Python.
// solved_dense, if given, is called with the dense result before the key fit starts.
template <typename Bake>
Solved solve_bake(Bake& bake, const std::optional<double>& key_tolerance,
                  const std::function<void(const sts::PathBakeResult&)>& solved_dense = {}, int spare_threads = 0) {
  {
    const std::lock_guard lock(fail_next_mutex);
    if (fail_next) {
      const std::string message = *fail_next;
      fail_next.reset();
      throw std::invalid_argument(message);
    }
  }
  Solved solved;
  {
    const sts::SpareThreads spare(spare_threads);
    solved.result = bake.solve();
  }
  if (solved_dense) solved_dense(solved.result);
  if (key_tolerance) {
    const auto& in = bake.input();
    solved.keys = fit_sparse_keys(solved.result, in.chain, in.world_from_armature, in.world_from_armature_per_frame,
                                  in.cameras, *key_tolerance);
  }
  return solved;
}

// The result dict of a solved bake.
py::dict solved_dict(Solved&& solved, const sts::ChainRest& chain, py::ssize_t frames,
                     const std::optional<double>& key_tolerance) {
  py::dict out;
  if (solved.keys) add_sparse_keys(out, std::move(*solved.keys), chain, *key_tolerance);
  result_dict(out, std::move(solved.result), chain, frames);
  return out;
}

// One persistent thread that runs bakes in the background, in the order given (a fresh thread per
// bake would cost as much as solving a hundred frames, and lose the key fit's per-thread scratch).
// A forked child starts its own.
class Runner {
 public:
  static Runner& get() {
    static std::mutex mutex;
    static Runner* runner = nullptr;
    const std::lock_guard lock(mutex);
    if (runner == nullptr || runner->pid_ != getpid()) runner = new Runner();  // never destroyed: it may be busy at exit
    return *runner;
  }
  void submit(std::function<void()> job) {
    {
      const std::lock_guard lock(mutex_);
      jobs_.push_back(std::move(job));
    }
    wake_.notify_one();
  }

 private:
  Runner() : pid_(getpid()) { std::thread([this] { loop(); }).detach(); }
  void loop() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [this] { return !jobs_.empty(); });
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      job();  // catches everything itself
    }
  }
  pid_t pid_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
};

// A bake whose input was accepted and whose frames are being solved on the Runner's thread.
// result() waits for it (without the GIL) and gives the result dict, or raises the solve's error.
class PendingBake {
 public:
  // make() gives the prepared bake (sts::PathBake or sts::KeyedBake): here already made
  // (check_first), or made on the Runner's thread too, where its input errors then arise.
  template <typename Bake>
  static PendingBake launch(std::function<std::shared_ptr<Bake>()> make, std::optional<double> key_tolerance) {
    auto state = std::make_shared<State>();
    auto bake = std::make_shared<std::shared_ptr<Bake>>();
    auto solved = std::make_shared<std::optional<Solved>>();
    state->to_dict = [bake, solved, key_tolerance] {
      const auto& in = (*bake)->input();
      return solved_dict(std::move(**solved), in.chain, static_cast<py::ssize_t>(in.cameras.size()), key_tolerance);
    };
    Runner::get().submit([state, make = std::move(make), bake, solved, key_tolerance] {
      std::exception_ptr error;
      // The channels that keep one value over every frame, told as soon as the frames are solved
      // (a sparse bake's caller writes their keys while the key fit runs).
      auto solved_dense = [&state](const sts::PathBakeResult& r) {
        const auto& channels = r.channels;
        std::vector<bool> constant(static_cast<size_t>(channels.cols()));
        std::vector<double> value(static_cast<size_t>(channels.cols()));
        for (Eigen::Index c = 0; c < channels.cols(); ++c) {
          constant[static_cast<size_t>(c)] = channels.rows() > 0 && (channels.col(c).array() == channels(0, c)).all();
          value[static_cast<size_t>(c)] = channels.rows() > 0 ? channels(0, c) : 0.0;
        }
        {
          const std::lock_guard lock(state->mutex);
          state->constant = std::move(constant);
          state->constant_value = std::move(value);
        }
        state->done.notify_all();
      };
      try {
        {
          // The caller makes its F-curves meanwhile: one thread is left to it while the input is
          // checked and the frames solved (the key fit, which the caller waits for, takes all).
          const sts::SpareThreads spare(1);
          *bake = make();
        }
        *solved = solve_bake(**bake, key_tolerance, solved_dense, key_tolerance ? 0 : 1);
      } catch (...) {
        error = std::current_exception();
      }
      {
        const std::lock_guard lock(state->mutex);
        state->error = error;
        state->finished = true;
      }
      state->done.notify_all();
    });
    return PendingBake(std::move(state));
  }

  bool done() const {
    const std::lock_guard lock(state_->mutex);
    return state_->finished;
  }

  // Waits for the frames to be solved (not for the key fit) and gives (constant, value): per
  // channel of the (F, n, 10) block flattened (10 i + k), whether it keeps one value over every
  // frame, and that value. Raises the bake's error if it failed before.
  py::tuple constant_channels() {
    {
      py::gil_scoped_release release;
      std::unique_lock lock(state_->mutex);
      state_->done.wait(lock, [this] { return state_->finished || state_->constant.has_value(); });
    }
    if (!state_->constant) {
      if (state_->error) std::rethrow_exception(state_->error);
      throw std::runtime_error("this bake's result was already taken");
    }
    const auto count = static_cast<py::ssize_t>(state_->constant->size());
    py::array_t<bool> constant(count);
    std::copy(state_->constant->begin(), state_->constant->end(), constant.mutable_data());
    return py::make_tuple(constant, array(state_->constant_value.data(), {count}));
  }

  py::dict result() {
    {
      py::gil_scoped_release release;
      std::unique_lock lock(state_->mutex);
      state_->done.wait(lock, [this] { return state_->finished; });
    }
    if (state_->taken) throw std::runtime_error("this bake's result was already taken");
    state_->taken = true;
    if (state_->error) std::rethrow_exception(state_->error);
    std::function<py::dict()> to_dict = std::move(state_->to_dict);
    return to_dict();
  }

 private:
  struct State {
    std::mutex mutex;
    std::condition_variable done;
    bool finished = false;
    bool taken = false;
    std::exception_ptr error;
    std::function<py::dict()> to_dict;  // with the GIL, once solved
    std::optional<std::vector<bool>> constant;  // once the frames are solved (constant_channels)
    std::vector<double> constant_value;
  };
  explicit PendingBake(std::shared_ptr<State> state) : state_(std::move(state)) {}
  std::shared_ptr<State> state_;
};

// Runs a bake on its input completed with the rig: its input is checked (ValueError on bad input),
// then its frames are solved, here without the GIL (a result dict), or, with background, on the
// Runner's thread while the caller goes on (a PendingBake). A background bake's input is checked
// here first (check_first), or on that thread too, its errors then raised by result().
template <typename Bake, typename Input>
py::object run_bake(Input& in, RigArgs&& rig, const std::optional<double>& key_tolerance, bool background,
                    bool check_first) {
  in.chain = std::move(rig.chain);
  in.world_from_armature = rig.world_from_armature;
  in.world_from_armature_per_frame = std::move(rig.world_from_armature_per_frame);
  in.cameras = std::move(rig.cameras);
  auto storage = std::make_shared<sts::PathBakeResult>(
      pooled_storage(in.chain, static_cast<Eigen::Index>(in.cameras.size())));
  if (background && !check_first) {
    auto input = std::make_shared<Input>(std::move(in));
    return py::cast(PendingBake::launch<Bake>(
        [input, storage] { return std::make_shared<Bake>(std::move(*input), std::move(*storage)); }, key_tolerance));
  }
  std::shared_ptr<Bake> bake;
  {
    py::gil_scoped_release release;
    bake = std::make_shared<Bake>(std::move(in), std::move(*storage));
  }
  if (background) return py::cast(PendingBake::launch<Bake>([bake] { return bake; }, key_tolerance));
  std::optional<Solved> solved;
  {
    py::gil_scoped_release release;
    solved = solve_bake(*bake, key_tolerance);
  }
  const auto frames = static_cast<py::ssize_t>(bake->input().cameras.size());
  return solved_dict(std::move(*solved), bake->input().chain, frames, key_tolerance);
}

py::object bake_path_following(const Array& stroke_ws, const std::optional<Array>& delta_time, bool use_pen_timing,
                             const Array& rest_as, const Array& length, const py::sequence& inherit_scale,
                             const Array& root_parent_pose_as, const Array& root_parent_rest_as,
                             const Array& world_from_armature, const Array& world_from_camera, bool orthographic,
                             double stretch_exaggeration, double max_stretch, const std::string& behavior,
                             bool arc_length, bool even_joints, const std::optional<std::vector<bool>>& inherit_rotation,
                             const std::optional<std::vector<bool>>& local_location,
                             const std::optional<std::vector<bool>>& connected, int common,
                             const std::string& bone_stretch, const std::optional<double>& key_tolerance,
                             bool background, bool check_first) {
  require_shape(stroke_ws, {-1, 3}, "stroke_ws (N by 3)");
  RigArgs rig = rig_args(rest_as, length, inherit_scale, inherit_rotation, local_location, connected, common,
                         root_parent_pose_as, root_parent_rest_as, world_from_armature, world_from_camera,
                         orthographic, even_joints, bone_stretch);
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
  return run_bake<sts::PathBake>(in, std::move(rig), key_tolerance, background, check_first);
}

py::object bake_keyframed(const std::vector<Array>& keys_ws, const Array& key_t, const Array& key_world_from_camera,
                        const Array& rest_as, const Array& length, const py::sequence& inherit_scale,
                        const Array& root_parent_pose_as, const Array& root_parent_rest_as,
                        const Array& world_from_armature, const Array& world_from_camera, bool orthographic,
                        bool even_joints, const std::optional<std::vector<bool>>& inherit_rotation,
                        const std::optional<std::vector<bool>>& local_location,
                        const std::optional<std::vector<bool>>& connected, int common,
                        const std::string& bone_stretch, const std::optional<double>& key_tolerance,
                        bool background, bool check_first) {
  const auto k = static_cast<py::ssize_t>(keys_ws.size());
  require_shape(key_t, {k}, "key_t (K)");
  require_shape(key_world_from_camera, {k, 4, 4}, "key_world_from_camera (K by 4 by 4)");
  RigArgs rig = rig_args(rest_as, length, inherit_scale, inherit_rotation, local_location, connected, common,
                         root_parent_pose_as, root_parent_rest_as, world_from_armature, world_from_camera,
                         orthographic, even_joints, bone_stretch);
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
  return run_bake<sts::KeyedBake>(in, std::move(rig), key_tolerance, background, check_first);
}

// The line a path-following bake follows in one view (sts::followed_line), from the stroke in
// that view and its u; corners: the bake's line_corners, or None to find them in this view.
py::tuple followed_line(const Array& points_vp, const Array& u, const std::optional<std::vector<Eigen::Index>>& corners) {
  require_shape(points_vp, {-1, 2}, "points_vp (N by 2)");
  require_shape(u, {points_vp.shape(0)}, "u (N)");
  const sts::Polyline2 drawn(Eigen::Map<const sts::Points2>(points_vp.data(), points_vp.shape(0), 2),
                             Eigen::Map<const Eigen::VectorXd>(u.data(), u.shape(0)));
  const std::vector<Eigen::Index> at = corners ? *corners : sts::line_corners(drawn, sts::detect_features(drawn));
  const sts::Polyline2 line = sts::followed_line(drawn, at);
  return py::make_tuple(array(line.points().data(), {line.size(), py::ssize_t(2)}),
                        array(line.parameters().data(), {line.size()}), at);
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
  // SPACETIME_SKETCH_THREADS: the most threads a bake uses (a render farm running a Blender per
  // core sets 1); unset or 0: the machine's threads, at most 4.
  if (const char* threads = std::getenv("SPACETIME_SKETCH_THREADS")) sts::set_max_threads(std::atoi(threads));
  m.def("max_threads", &sts::max_threads, "The most threads a bake uses (SPACETIME_SKETCH_THREADS, or set_max_threads).");
  m.def("set_max_threads", &sts::set_max_threads, py::arg("threads"),
        "Sets the most threads a bake uses (at most 4; 0 or less: the default). Results do not depend on it.");
  m.def("clean_timing", &clean_timing, py::arg("points"), py::arg("delta_time") = py::none(),
        R"(Parameter u in [0, 1] of each stroke sample, from the pen's timing when it is usable.

Returns (u, source, note, samples_retimed); source is "pen" or "index".)");
  m.def("followed_line", &followed_line, py::arg("points_vp"), py::arg("u"), py::arg("corners") = py::none(),
        R"(The line a path-following bake makes the body follow, in one view: a C1 curve through the
stroke's samples (N x 2 view-plane points, their u), with corners at the given samples (a bake's
"line_corners"; None: the cusps and sharp turns found here).

Returns (points M x 2, u M, corners).)");
  py::class_<PendingBake>(m, "PendingBake",
                          "A bake whose input was accepted and whose frames are being solved in the background.")
      .def("done", &PendingBake::done, "Whether the solve has finished (result() would not wait).")
      .def("constant_channels", &PendingBake::constant_channels,
           "Waits for the frames (not the key fit) and gives (constant, value): per channel of the result's "
           "(F, n, 10) block, flattened, whether it keeps one value over every frame, and that value.")
      .def("result", &PendingBake::result,
           "Waits for the solve (releasing the GIL) and gives the bake's result dict, once; raises ValueError if the solve failed.");
  m.def("_fail_next_solve", [](const std::string& message) {
    const std::lock_guard lock(fail_next_mutex);
    fail_next = message;
  }, py::arg("message"), "Tests only: the next bake's solve (after its input is checked) raises ValueError(message).");
  m.def("bake_path_following", &bake_path_following, py::arg("stroke_ws"), py::arg("delta_time"),
        py::arg("use_pen_timing"), py::arg("rest_as"), py::arg("length"), py::arg("inherit_scale"),
        py::arg("root_parent_pose_as"), py::arg("root_parent_rest_as"), py::arg("world_from_armature"),
        py::arg("world_from_camera"), py::arg("orthographic"), py::arg("stretch_exaggeration") = 1.0,
        py::arg("max_stretch") = std::numeric_limits<double>::infinity(), py::arg("behavior") = "auto",
        py::arg("arc_length") = false, py::arg("even_joints") = false, py::arg("inherit_rotation") = py::none(), py::arg("local_location") = py::none(),
        py::arg("connected") = py::none(), py::arg("common") = 0, py::arg("bone_stretch") = "stretch",
        py::arg("key_tolerance") = py::none(), py::arg("background") = false, py::arg("check_first") = true,
        R"(One stroke read as a space-time curve, matched to a chain of bones at every frame.

stroke_ws: N by 3 world-space samples; delta_time: N pen times or None.
The body line: n bones in line order from the start bone to the end bone; bone `common` is the
common ancestor of the two ends (0 for a plain chain from a root bone down to a tip bone): bones
before it are each the child of the next, bones after it each the child of the previous.
rest_as: n by 4 by 4 bone rest matrices (Bone.matrix_local); length: n bone lengths;
inherit_scale: n of Bone.inherit_scale ("FULL", "FIX_SHEAR", "AVERAGE", "ALIGNED", "NONE",
"NONE_LEGACY"; True and False mean FULL and NONE); inherit_rotation, local_location, connected: n
flags each (Bone.use_inherit_rotation, use_local_location, use_connect), None for Blender's defaults.
root_parent_pose_as / root_parent_rest_as: the common ancestor's parent's pose and rest matrices
(identity if none). world_from_armature: the armature object's matrix_world, 4 by 4, or F by 4 by 4
when it moves; world_from_camera: F by 4 by 4, one per frame.
bone_stretch: "stretch" (along the bone, the paper), "volume" (the other axes by 1/sqrt) or "rigid"
(lengths kept, depth solved; out_of_reach counts bone-frames the line was beyond reach).
Returns a dict: location (F, n, 3), rotation (F, n, 4; w x y z), scale (F, n, 3) local channels;
joints_as (F, J, 3) solved joints in armature space; targets_vp (F, J, 2); joint_bones: J of
(bone index, "head" or "tail"); u; body_ratio; joint_parameters; timing_source; timing_note;
samples_retimed; fallbacks; out_of_reach.
key_tolerance: when given, also fit sparse Bezier keys (one set of key frames for the whole line)
keeping every joint within key_tolerance of the line's length in the view of the dense solution;
the result's "sparse" then holds frames (K,) frame indices, left_frame / right_frame (K,) handle
frame indices, and for "rotation", "scale", "location" dicts of value, left_value, right_value
(K, n, width), plus max_error.
background: when true, the input is checked here (ValueError on bad input), then the frames are
solved on a background thread and a PendingBake is returned at once: its result() waits for the
solve and gives the dict (or raises ValueError), so the caller can do other work meanwhile.
check_first: false to check the input on the background thread too (only the arrays' shapes are
checked here): its errors are then raised by result(), and the caller's work starts sooner.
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
        py::arg("orthographic"), py::arg("even_joints") = false, py::arg("inherit_rotation") = py::none(), py::arg("local_location") = py::none(),
        py::arg("connected") = py::none(), py::arg("common") = 0, py::arg("bone_stretch") = "stretch",
        py::arg("key_tolerance") = py::none(), py::arg("background") = false, py::arg("check_first") = true,
        R"(Keyframed lines of action (one line per key) matched to a chain of bones at every frame.

keys_ws: K arrays (N_k by 3) of world-space key lines; key_t: K strictly increasing key times
((frame - first) / (last - first)); key_world_from_camera: K by 4 by 4, the camera at each key's frame.
Other arguments and the result as bake_path_following (no timing or body ratio).
Raises ValueError with a one-line reason on bad input.)");
  bind_key_fit(m);
}
