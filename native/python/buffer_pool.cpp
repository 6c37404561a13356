#include "buffer_pool.hpp"

namespace sts_py {

BufferPool& BufferPool::get() {
  static BufferPool* pool = new BufferPool();
  return *pool;
}

ResultMatrix BufferPool::take(Eigen::Index size) {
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

void BufferPool::give(ResultMatrix&& m) {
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

pybind11::array_t<double> adopt(ResultMatrix&& m, std::vector<pybind11::ssize_t> shape) {
  auto* heap = new ResultMatrix(std::move(m));
  pybind11::capsule owner(heap, [](void* p) {
    auto* matrix = static_cast<ResultMatrix*>(p);
    BufferPool::get().give(std::move(*matrix));
    delete matrix;
  });
  return pybind11::array_t<double>(shape, heap->data(), owner);
}

}  // namespace sts_py
