// parallel_chunks: every index once, on several threads, errors passed back, callers at once; and
// a bake whose frames are solved on several threads equals the same bake on one, bit for bit.
#include "spacetime_sketch/bake.hpp"
#include "spacetime_sketch/parallel.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#if !defined(_WIN32)
#include <csignal>
#include <sys/wait.h>
#include <unistd.h>
#endif

#include "test_util.hpp"

namespace sts {
namespace {

// Restores the default thread count when a test ends.
struct Threads {
  explicit Threads(int k) { set_max_threads(k); }
  ~Threads() { set_max_threads(0); }
};

TEST(Parallel, EveryIndexOnceInContiguousChunks) {
  const Threads threads(4);
  for (const int count : {0, 1, 7, 8, 9, 100, 1001}) {
    for (const int min_chunk : {1, 3, 50}) {
      std::vector<std::atomic<int>> seen(static_cast<size_t>(count));
      std::mutex m;
      std::vector<std::pair<int, int>> chunks;
      parallel_chunks(count, min_chunk, [&](int begin, int end) {
        for (int i = begin; i < end; ++i) ++seen[static_cast<size_t>(i)];
        const std::lock_guard lock(m);
        chunks.emplace_back(begin, end);
      });
      for (int i = 0; i < count; ++i) EXPECT_EQ(seen[static_cast<size_t>(i)], 1) << count << " " << min_chunk << " " << i;
      // At most 4 chunks, none smaller than min_chunk unless there is one chunk.
      EXPECT_LE(chunks.size(), 4u);
      if (chunks.size() > 1) {
        for (const auto& [b, e] : chunks) EXPECT_GE(e - b, min_chunk);
      }
      if (count >= 4 * min_chunk && count > 0) {
        EXPECT_EQ(chunks.size(), 4u) << count << " " << min_chunk;
      }
    }
  }
}

TEST(Parallel, RunsOnOtherThreads) {
  const Threads threads(2);
  std::mutex m;
  std::set<std::thread::id> ids;
  for (int round = 0; round < 20; ++round) {
    parallel_chunks(2, 1, [&](int, int) {
      const std::lock_guard lock(m);
      ids.insert(std::this_thread::get_id());
    });
  }
  EXPECT_EQ(ids.size(), 2u);
  EXPECT_TRUE(ids.count(std::this_thread::get_id()));
}

TEST(Parallel, OneThreadRunsHere) {
  const Threads threads(1);
  EXPECT_EQ(max_threads(), 1);
  int calls = 0;
  parallel_chunks(1000, 1, [&](int begin, int end) {
    ++calls;
    EXPECT_EQ(begin, 0);
    EXPECT_EQ(end, 1000);
  });
  EXPECT_EQ(calls, 1);
}

TEST(Parallel, SpareThreadsAreLeftFreeOnThisThreadOnly) {
  const Threads threads(4);
  auto chunks = [] {
    std::atomic<int> calls{0};
    parallel_chunks(1000, 1, [&](int, int) { ++calls; });
    return calls.load();
  };
  EXPECT_EQ(chunks(), 4);
  {
    const SpareThreads spare(1);
    EXPECT_EQ(chunks(), 3);
    {
      const SpareThreads more(9);  // never fewer than one
      EXPECT_EQ(chunks(), 1);
    }
    EXPECT_EQ(chunks(), 3);
    int elsewhere = 0;  // another thread's calls are not affected
    std::thread([&] { elsewhere = chunks(); }).join();
    EXPECT_EQ(elsewhere, 4);
  }
  EXPECT_EQ(chunks(), 4);
}

TEST(Parallel, DefaultIsRestoredAndBounded) {
  set_max_threads(99);
  EXPECT_EQ(max_threads(), 4);
  set_max_threads(0);
  EXPECT_GE(max_threads(), 1);
  EXPECT_LE(max_threads(), 4);
}

TEST(Parallel, TheFirstChunksErrorIsRethrown) {
  const Threads threads(4);
  for (int round = 0; round < 10; ++round) {
    try {
      parallel_chunks(400, 10, [&](int begin, int) {
        if (begin >= 100) throw std::invalid_argument("chunk at " + std::to_string(begin));
      });
      FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_STREQ(e.what(), "chunk at 100");  // chunk 1 of [0,100) [100,200) [200,300) [300,400)
    }
  }
  // The workers are still there and well.
  std::atomic<int> sum{0};
  parallel_chunks(400, 10, [&](int begin, int end) { sum += end - begin; });
  EXPECT_EQ(sum, 400);
}

TEST(Parallel, CallersAtOnceAllFinish) {
  const Threads threads(4);
  std::atomic<long> total{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      for (int round = 0; round < 200; ++round) {
        parallel_chunks(64, 4, [&](int begin, int end) { total += end - begin; });
      }
    });
  }
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(total, 4L * 200 * 64);
}

#if !defined(_WIN32)
TEST(Parallel, AForkedChildHasWorkersOfItsOwn) {
  // A pipeline may fork after a bake (Python's multiprocessing): the child has none of the
  // parent's threads, and must not wait for them.
  const Threads threads(2);
  std::atomic<int> sum{0};
  parallel_chunks(100, 1, [&](int begin, int end) { sum += end - begin; });  // the parent's workers exist
  ASSERT_EQ(sum, 100);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::atomic<int> in_child{0};
    std::set<std::thread::id> ids;
    std::mutex m;
    for (int round = 0; round < 5; ++round) {
      parallel_chunks(100, 1, [&](int begin, int end) {
        in_child += end - begin;
        const std::lock_guard lock(m);
        ids.insert(std::this_thread::get_id());
      });
    }
    _exit(in_child == 500 && ids.size() == 2 ? 0 : 1);
  }
  int status = 0;
  for (int waited = 0; waited < 200; ++waited) {  // at most 10 s: a child that hangs fails the test
    if (waitpid(child, &status, WNOHANG) == child) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (waited == 199) {
      kill(child, SIGKILL);
      waitpid(child, &status, 0);
      FAIL() << "the forked child hung in parallel_chunks";
    }
  }
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}
#endif

// ----- A bake on several threads is the bake on one --------------------------------------------

BakeInput big_bake(bool rigid) {
  BakeInput in;
  const test::RecordedStroke s = test::load_stroke("loops2_steady");
  test::curve_of(in).stroke_ws = s.position;
  test::curve_of(in).delta_time = s.delta_time;
  Points3 joints(33, 3);
  for (int j = 0; j <= 32; ++j) joints.row(j) << 0.02 * std::sin(j), 0.09 * j, 0.01 * j;
  std::vector<double> rolls(32);
  for (int i = 0; i < 32; ++i) rolls[static_cast<size_t>(i)] = 0.3 * i;
  in.rig.chain = test::make_chain(joints, rolls);
  if (rigid) in.rig.chain.bone_stretch = BoneStretch::kRigid;
  for (int f = 0; f < 250; ++f) {  // a camera that moves: a line of its own at each frame
    const double t = f / 249.0;
    in.rig.cameras.push_back(test::look_at(Vec3(30.0, 4.0 * t, 3.0 - 2.0 * t), Vec3(0.0, 0.0, 2.0), Vec3::UnitZ(), !rigid));
  }
  return in;
}

TEST(Parallel, BakeOnSeveralThreadsEqualsBakeOnOne) {
  for (const bool rigid : {false, true}) {
    SCOPED_TRACE(rigid ? "rigid" : "stretch");
    const BakeInput in = big_bake(rigid);
    BakeResult one, several;
    {
      const Threads threads(1);
      one = bake(in);
    }
    {
      const Threads threads(4);
      several = bake(in);
    }
    ASSERT_EQ(one.channels.rows(), 250);
    EXPECT_TRUE((one.channels.array() == several.channels.array()).all());
    EXPECT_TRUE((one.joints_as.array() == several.joints_as.array()).all());
    EXPECT_TRUE((one.targets_vp.array() == several.targets_vp.array()).all());
    EXPECT_EQ(one.fallbacks, several.fallbacks);
    EXPECT_EQ(one.out_of_reach, several.out_of_reach);
    // Continuous quaternions across the chunks' seams too.
    for (Eigen::Index f = 1; f < 250; ++f) {
      for (int i = 0; i < 32; ++i) EXPECT_GE(several.rotation(f, i).coeffs().dot(several.rotation(f - 1, i).coeffs()), 0.0);
    }
    if (rigid) {
      EXPECT_GT(one.out_of_reach, 0) << "the fixture should reach out of reach somewhere";
    }
  }
}

TEST(Parallel, SparseKeysOnSeveralThreadsEqualOne) {
  // The key fit measures its error on worker threads: the same keys, bit for bit.
  const BakeInput in = big_bake(false);
  const BakeResult dense = bake(in);
  SparseBakeKeys one, several;
  {
    const Threads threads(1);
    one = fit_bake_keys(dense, in.rig, 0.002);
  }
  {
    const Threads threads(4);
    several = fit_bake_keys(dense, in.rig, 0.002);
    // Twice: what a fit keeps for the next one on its thread must not leak into it.
    several = fit_bake_keys(dense, in.rig, 0.002);
  }
  EXPECT_EQ(one.fit.keys.frames, several.fit.keys.frames);
  EXPECT_TRUE((one.fit.keys.value.array() == several.fit.keys.value.array()).all());
  EXPECT_TRUE((one.handles.left_value.array() == several.handles.left_value.array()).all());
  EXPECT_EQ(one.fit.max_error, several.fit.max_error);
  EXPECT_TRUE((one.fit.error.array() == several.fit.error.array()).all());
  EXPECT_GT(one.fit.error.maxCoeff(), 0.0);
}

}  // namespace
}  // namespace sts
