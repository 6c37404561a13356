// What the benchmarks share: the best wall time of repeated runs (the machines are shared and
// noisy, so the best of several runs is the figure; nothing fails on time).
#pragma once

#include <algorithm>
#include <chrono>

namespace bench {

// Best wall time (ms) of `repeats` calls of run().
template <typename F>
double best_ms(int repeats, F&& run) {
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    run();
    const std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
    best = std::min(best, took.count());
  }
  return best;
}

}  // namespace bench
