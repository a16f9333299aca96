#include "capture/sim/worker_pool.h"

#include <algorithm>

namespace omnipolar::capture {

WorkerPool::WorkerPool(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (int k = 1; k < threads; ++k) workers_.emplace_back([this] { WorkerLoop(); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard lock(mutex_);
    quit_ = true;
  }
  start_.notify_all();
  for (std::thread& worker : workers_) worker.join();
}

void WorkerPool::RunBlocks() {
  for (;;) {
    const int begin = next_.fetch_add(block_, std::memory_order_relaxed);
    if (begin >= count_) return;
    (*body_)(begin, std::min(count_, begin + block_));
  }
}

void WorkerPool::WorkerLoop() {
  std::uint64_t seen = 0;
  std::unique_lock lock(mutex_);
  for (;;) {
    start_.wait(lock, [&] { return quit_ || generation_ != seen; });
    if (quit_) return;
    seen = generation_;
    lock.unlock();
    RunBlocks();
    lock.lock();
    // The owner waits for every worker, also one that woke after the blocks were gone: then no
    // worker can still be reading body_ when ParallelFor returns.
    if (--running_ == 0) done_.notify_one();
  }
}

void WorkerPool::ParallelFor(int count, int block, const std::function<void(int, int)>& body) {
  if (count <= 0) return;
  block = std::max(1, block);
  if (workers_.empty()) {
    for (int begin = 0; begin < count; begin += block) body(begin, std::min(count, begin + block));
    return;
  }
  {
    std::lock_guard lock(mutex_);
    body_ = &body;
    count_ = count;
    block_ = block;
    next_.store(0, std::memory_order_relaxed);
    running_ = static_cast<int>(workers_.size());
    ++generation_;
  }
  start_.notify_all();
  RunBlocks();
  std::unique_lock lock(mutex_);
  done_.wait(lock, [&] { return running_ == 0; });
  body_ = nullptr;
}

}  // namespace omnipolar::capture
