#include "pending.hpp"

#include "convert.hpp"

#include <unistd.h>

#include <deque>
#include <thread>

#include "spacetime_sketch/parallel.hpp"

namespace sts_py {

namespace {

std::mutex fail_next_mutex;
std::optional<std::string> fail_next;

// What a bake's solve gives: the dense result, and the sparse keys when asked for.
struct Solved {
  sts::BakeResult result;
  std::optional<sts::SparseBakeKeys> keys;
};

// Solves a prepared bake and fits its sparse keys: no Python. solved_dense, if given, is called
// with the dense result before the key fit starts.
Solved solve_bake(sts::Bake& bake, const std::optional<double>& key_tolerance,
                  const std::function<void(const sts::BakeResult&)>& solved_dense = {}, int spare_threads = 0) {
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
  if (key_tolerance) solved.keys = fit_sparse_keys(solved.result, bake.input().rig, *key_tolerance);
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

}  // namespace

struct PendingBake::State {
  std::mutex mutex;
  std::condition_variable done;
  bool finished = false;
  bool taken = false;
  std::exception_ptr error;
  std::function<py::dict()> to_dict;          // with the GIL, once solved
  std::optional<std::vector<bool>> constant;  // once the frames are solved (constant_channels)
  std::vector<double> constant_value;
};

PendingBake PendingBake::launch(std::function<std::shared_ptr<sts::Bake>()> make, std::optional<double> key_tolerance) {
  auto state = std::make_shared<State>();
  auto bake = std::make_shared<std::shared_ptr<sts::Bake>>();
  auto solved = std::make_shared<std::optional<Solved>>();
  state->to_dict = [bake, solved, key_tolerance] {
    const auto& in = (*bake)->input();
    return solved_dict(std::move(**solved), in.rig.chain, static_cast<py::ssize_t>(in.rig.cameras.size()),
                       key_tolerance);
  };
  Runner::get().submit([state, make = std::move(make), bake, solved, key_tolerance] {
    std::exception_ptr error;
    // The channels that keep one value over every frame, told as soon as the frames are solved
    // (a sparse bake's caller writes their keys while the key fit runs).
    auto solved_dense = [&state](const sts::BakeResult& r) {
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

bool PendingBake::done() const {
  const std::lock_guard lock(state_->mutex);
  return state_->finished;
}

py::tuple PendingBake::constant_channels() {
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

py::dict PendingBake::result() {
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

namespace {

std::shared_ptr<sts::BakeResult> storage_for(const sts::BakeInput& in) {
  return std::make_shared<sts::BakeResult>(
      pooled_storage(in.rig.chain, static_cast<Eigen::Index>(in.rig.cameras.size())));
}

}  // namespace

SteppedBake::SteppedBake(sts::BakeInput&& in, std::optional<double> key_tolerance) : key_tolerance_(key_tolerance) {
  auto storage = storage_for(in);
  py::gil_scoped_release release;
  bake_ = std::make_shared<sts::Bake>(std::move(in), std::move(*storage));
}

py::ssize_t SteppedBake::frames() const { return static_cast<py::ssize_t>(bake_->frame_count()); }

py::ssize_t SteppedBake::solved() const { return static_cast<py::ssize_t>(bake_->frames_solved()); }

py::ssize_t SteppedBake::solve_next(py::ssize_t count) {
  if (finished_) throw std::runtime_error("this bake was already finished");
  py::gil_scoped_release release;
  return static_cast<py::ssize_t>(bake_->solve_next(static_cast<Eigen::Index>(count)));
}

PendingBake SteppedBake::finish() {
  if (finished_) throw std::runtime_error("this bake was already finished");
  finished_ = true;
  return PendingBake::launch([bake = bake_] { return bake; }, key_tolerance_);
}

py::object run_bake(sts::BakeInput&& in, const std::optional<double>& key_tolerance, bool background, bool check_first) {
  auto storage = storage_for(in);
  if (background && !check_first) {
    auto input = std::make_shared<sts::BakeInput>(std::move(in));
    return py::cast(PendingBake::launch(
        [input, storage] { return std::make_shared<sts::Bake>(std::move(*input), std::move(*storage)); },
        key_tolerance));
  }
  std::shared_ptr<sts::Bake> bake;
  {
    py::gil_scoped_release release;
    bake = std::make_shared<sts::Bake>(std::move(in), std::move(*storage));
  }
  if (background) return py::cast(PendingBake::launch([bake] { return bake; }, key_tolerance));
  std::optional<Solved> solved;
  {
    py::gil_scoped_release release;
    solved = solve_bake(*bake, key_tolerance);
  }
  const auto frames = static_cast<py::ssize_t>(bake->input().rig.cameras.size());
  return solved_dict(std::move(*solved), bake->input().rig.chain, frames, key_tolerance);
}

void fail_next_solve(const std::string& message) {
  const std::lock_guard lock(fail_next_mutex);
  fail_next = message;
}

}  // namespace sts_py
