// Bakes run from Python: here and now without the GIL, or on one persistent background thread
// (PendingBake) while the caller makes its F-curves.
#pragma once

#include "spacetime_sketch/bake.hpp"

#include <pybind11/pybind11.h>

#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace sts_py {

namespace py = pybind11;

// A bake whose input was accepted (or is being checked) and whose frames are being solved on the
// background thread. result() waits for it (without the GIL) and gives the result dict, or raises
// the bake's error.
class PendingBake {
 public:
  // make() gives the prepared bake: here already made (its input checked), or made on the
  // background thread too, where its input errors then arise.
  static PendingBake launch(std::function<std::shared_ptr<sts::Bake>()> make, std::optional<double> key_tolerance);

  bool done() const;
  // Waits for the frames to be solved (not for the key fit) and gives (constant, value): per
  // channel of the (F, n, 10) block flattened (10 i + k), whether it keeps one value over every
  // frame, and that value. Raises the bake's error if it failed before.
  py::tuple constant_channels();
  py::dict result();

 private:
  struct State;
  explicit PendingBake(std::shared_ptr<State> state) : state_(std::move(state)) {}
  std::shared_ptr<State> state_;
};

// A bake whose frames its caller solves a few at a time (a bake that shows its progress and may be
// stopped between steps), then finishes as a background bake: the same result to the bit as
// run_bake's. Its input is checked when it is made (std::invalid_argument, ValueError in Python).
class SteppedBake {
 public:
  SteppedBake(sts::BakeInput&& in, std::optional<double> key_tolerance);
  py::ssize_t frames() const;
  py::ssize_t solved() const;
  // Solves the next `count` frames here (without the GIL); returns how many are solved now.
  py::ssize_t solve_next(py::ssize_t count);
  // The frames left solved, and the bake finished (the key fit too), on the background thread.
  PendingBake finish();

 private:
  std::shared_ptr<sts::Bake> bake_;
  std::optional<double> key_tolerance_;
  bool finished_ = false;
};

// Runs a bake: its input is checked (ValueError on bad input), then its frames are solved, here
// without the GIL (a result dict), or, with background, on the background thread while the caller
// goes on (a PendingBake). A background bake's input is checked here first (check_first), or on
// that thread too, its errors then raised by result().
py::object run_bake(sts::BakeInput&& in, const std::optional<double>& key_tolerance, bool background, bool check_first);

// Tests only: the next bake's solve (after its input is checked) fails with this message, as a
// solve that fails after its input was accepted would. Registered in the module only when the
// environment asks for test hooks (SPACETIME_SKETCH_TEST_HOOKS=1).
void fail_next_solve(const std::string& message);

}  // namespace sts_py
