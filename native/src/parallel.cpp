#include "spacetime_sketch/parallel.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>

#if !defined(_WIN32)
#include <unistd.h>
#endif
#include <vector>

namespace sts {

namespace {

constexpr int kMostThreads = 4;

// This process (a child made by fork() is another one; Windows has no fork()).
long current_process() {
#if defined(_WIN32)
  return 0;
#else
  return static_cast<long>(getpid());
#endif
}

int default_threads() {
  const unsigned hw = std::thread::hardware_concurrency();
  return std::clamp(hw == 0 ? 1 : static_cast<int>(hw), 1, kMostThreads);
}

std::atomic<int> g_max_threads{default_threads()};
thread_local int t_spare_threads = 0;  // SpareThreads, for this thread's calls

// Worker threads that wait for one job at a time. Never destroyed: the threads live as long as the
// process (they sleep when idle), so nothing has to be joined while Python or Blender shuts down.
class Workers {
 public:
  // The process's workers. A child made by fork() has none of its parent's threads (and maybe a
  // lock a parent's thread held): it starts a set of its own, leaving the parent's untouched.
  static Workers& get() {
    static std::atomic<Workers*> workers{nullptr};
    Workers* w = workers.load();
    if (w == nullptr || w->pid_ != current_process()) {
      static std::mutex* creating = new std::mutex();
      const std::lock_guard lock(*creating);
      w = workers.load();
      if (w == nullptr || w->pid_ != current_process()) {
        w = new Workers();
        workers.store(w);
      }
    }
    return *w;
  }

  // The lock a caller holds while it uses the workers (try_lock: a second caller runs alone).
  std::mutex& user() { return user_; }

  // Runs job(1) .. job(count) on workers 0 .. count - 1 and local() on the calling thread
  // meanwhile, then waits for the workers (count <= kMostThreads - 1).
  void run(int count, const std::function<void(int)>& job, const std::function<void()>& local) {
    {
      const std::lock_guard lock(mutex_);
      job_ = &job;
      active_ = count;
      pending_ = count;
      ++generation_;
    }
    wake_.notify_all();
    local();
    std::unique_lock lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    job_ = nullptr;
  }

  // Starts workers until there are count (throws std::system_error when a thread cannot start).
  void ensure(int count) {
    while (static_cast<int>(threads_.size()) < count) {
      const int index = static_cast<int>(threads_.size());
      unsigned generation;  // the worker waits for the next job, not one that starts before it runs
      {
        const std::lock_guard lock(mutex_);
        generation = generation_;
      }
      threads_.emplace_back([this, index, generation] { loop(index, generation); });
      threads_.back().detach();
    }
  }

 private:
  Workers() = default;

  void loop(int index, unsigned seen) {
    std::unique_lock lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      if (index >= active_) continue;
      const std::function<void(int)>* job = job_;
      lock.unlock();
      (*job)(index + 1);
      lock.lock();
      if (--pending_ == 0) done_.notify_one();
    }
  }

  const long pid_ = current_process();
  std::mutex user_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::vector<std::thread> threads_;
  const std::function<void(int)>* job_ = nullptr;
  unsigned generation_ = 0;
  int active_ = 0;
  int pending_ = 0;
};

}  // namespace

void set_max_threads(int threads) { g_max_threads = threads <= 0 ? default_threads() : std::min(threads, kMostThreads); }

int max_threads() { return g_max_threads; }

SpareThreads::SpareThreads(int threads) : previous_(t_spare_threads) { t_spare_threads = std::max(0, threads); }
SpareThreads::~SpareThreads() { t_spare_threads = previous_; }

void parallel_chunks(int count, int min_chunk, const std::function<void(int, int)>& chunk) {
  const int allowed = std::max(1, g_max_threads.load() - t_spare_threads);
  const int threads = std::min(allowed, count / std::max(1, min_chunk));
  if (threads < 2) {
    if (count > 0) chunk(0, count);
    return;
  }
  Workers& workers = Workers::get();
  std::unique_lock<std::mutex> in_use(workers.user(), std::try_to_lock);
  if (!in_use.owns_lock()) {
    chunk(0, count);
    return;
  }
  try {
    workers.ensure(threads - 1);
  } catch (const std::system_error&) {  // no thread to be had: all here
    chunk(0, count);
    return;
  }
  std::vector<std::exception_ptr> errors(static_cast<size_t>(threads));
  auto part = [&](int k) {
    try {
      chunk(static_cast<int>(static_cast<long long>(count) * k / threads),
            static_cast<int>(static_cast<long long>(count) * (k + 1) / threads));
    } catch (...) {
      errors[static_cast<size_t>(k)] = std::current_exception();
    }
  };
  // The workers take chunks 1 .. threads - 1 while this thread does chunk 0.
  workers.run(threads - 1, part, [&] { part(0); });
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace sts
