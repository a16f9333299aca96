// A fixed set of threads that run one parallel loop at a time: the renderer's way of using both
// cores of the appliance without paying for a thread start per frame.
//
// Threading: ParallelFor is called by one thread at a time (the pool's owner); it runs blocks on
// the calling thread too and returns when every block is done. The body must not throw.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace omnipolar::capture {

class WorkerPool {
 public:
  // threads >= 1 in all, the caller's included (so threads - 1 are started); 0 means
  // std::thread::hardware_concurrency().
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  // Calls body(begin, end) over [0, count) in blocks of at most `block` items, handed out in
  // order to whichever thread is free (so a core that another process holds slows nothing but
  // its own share).
  void ParallelFor(int count, int block, const std::function<void(int, int)>& body);

 private:
  void WorkerLoop();
  void RunBlocks();

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_;
  std::condition_variable done_;
  std::uint64_t generation_ = 0;
  int running_ = 0;
  bool quit_ = false;
  const std::function<void(int, int)>* body_ = nullptr;
  int count_ = 0;
  int block_ = 1;
  std::atomic<int> next_{0};
};

}  // namespace omnipolar::capture
