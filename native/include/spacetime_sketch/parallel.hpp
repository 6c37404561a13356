// Splitting independent work (the frames of a bake) between the calling thread and a few
// persistent workers.
#pragma once

#include <functional>

namespace sts {

// Runs chunk(begin, end) over [0, count) cut into contiguous chunks, one per thread: the calling
// thread takes the first, persistent worker threads the others, and the call returns when all are
// done. The workers are started on first use and then wait for work (starting a thread costs about
// as much as solving a hundred frames, so they are kept). Runs everything on the calling thread
// when count < 2 * min_chunk, when only one thread is allowed (set_max_threads), or while another
// call is using the workers. An exception thrown by a chunk is rethrown here (the first one, by
// chunk order). chunk must be safe to run concurrently on disjoint ranges.
void parallel_chunks(int count, int min_chunk, const std::function<void(int begin, int end)>& chunk);

// The most threads parallel_chunks uses, the calling one included: the hardware's threads, at most
// 4, by default; set_max_threads(k) sets it to k (at most 4), and k <= 0 restores the default.
// Results never depend on it.
void set_max_threads(int threads);
int max_threads();

// While it lives, parallel_chunks called on this thread leaves `threads` of the allowed threads
// free (but always uses one): a bake solved in the background leaves one to its caller, who goes
// on meanwhile. Results never depend on it.
class SpareThreads {
 public:
  explicit SpareThreads(int threads);
  ~SpareThreads();
  SpareThreads(const SpareThreads&) = delete;
  SpareThreads& operator=(const SpareThreads&) = delete;

 private:
  int previous_;
};

}  // namespace sts
