// Result buffers given back when their numpy arrays die, for the next bake to write into: a
// repeated bake (the panel's Bake pressed again, a live re-bake, a pipeline baking shot after shot)
// then touches no fresh memory, which costs more than the solve in a virtual machine (each first
// touch of a page faults).
#pragma once

#include <pybind11/numpy.h>

#include <Eigen/Core>

#include <cstddef>
#include <mutex>
#include <vector>

namespace sts_py {

using ResultMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Holds at most kMostBytes, newest first; never destroyed (arrays may die at exit).
class BufferPool {
 public:
  static BufferPool& get();
  // A buffer of exactly `size` doubles, or an empty matrix when none is kept.
  ResultMatrix take(Eigen::Index size);
  void give(ResultMatrix&& m);

 private:
  static constexpr size_t kMostBytes = size_t(32) << 20;
  std::mutex mutex_;
  std::vector<ResultMatrix> kept_;
  size_t bytes_ = 0;
};

// A numpy array that takes over a result matrix's buffer (no copy), and gives it to the pool when
// the array dies.
pybind11::array_t<double> adopt(ResultMatrix&& m, std::vector<pybind11::ssize_t> shape);

}  // namespace sts_py
