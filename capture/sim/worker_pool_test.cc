// The renderer's thread pool: every index is run exactly once, on every thread count, over
// many back-to-back loops (the pattern of one loop a frame), and the work really is shared.
#include "capture/sim/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace omnipolar::capture {
namespace {

TEST(WorkerPool, RunsEveryIndexExactlyOnceForAnyThreadCountCountAndBlock) {
  for (int threads : {1, 2, 3}) {
    WorkerPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    for (int count : {0, 1, 7, 64, 1000}) {
      for (int block : {1, 5, 16, 2000}) {
        std::vector<std::atomic<int>> hits(count);
        pool.ParallelFor(count, block, [&](int begin, int end) {
          EXPECT_LE(end - begin, block);
          for (int k = begin; k < end; ++k) ++hits[k];
        });
        for (int k = 0; k < count; ++k) {
          ASSERT_EQ(hits[k].load(), 1)
              << threads << " threads, count " << count << ", block " << block << ", index " << k;
        }
      }
    }
  }
}

TEST(WorkerPool, BackToBackLoopsNeverOverlapOrLoseWork) {
  WorkerPool pool(2);
  std::atomic<long> total{0};
  for (int loop = 0; loop < 2000; ++loop) {
    std::atomic<int> in_loop{0};
    pool.ParallelFor(8, 1, [&](int begin, int end) {
      in_loop += end - begin;
      total += end - begin;
    });
    // When ParallelFor returns, all of this loop's blocks are done.
    ASSERT_EQ(in_loop.load(), 8) << "loop " << loop;
  }
  EXPECT_EQ(total.load(), 2000L * 8);
}

TEST(WorkerPool, SharesTheBlocksBetweenThreads) {
  WorkerPool pool(2);
  std::mutex mutex;
  std::set<std::thread::id> ids;
  // Blocks that take a little while, so that the worker wakes before the caller is done.
  for (int attempt = 0; attempt < 20 && ids.size() < 2; ++attempt) {
    pool.ParallelFor(64, 1, [&](int, int) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      std::lock_guard lock(mutex);
      ids.insert(std::this_thread::get_id());
    });
  }
  EXPECT_EQ(ids.size(), 2u);
}

}  // namespace
}  // namespace omnipolar::capture
