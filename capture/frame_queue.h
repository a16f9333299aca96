// A bounded queue of frames from a capture thread to the owner thread. When the reader falls
// behind, the oldest frame is dropped (a live view wants the newest) and counted.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

#include "capture/frame.h"
#include "capture/status.h"

namespace omnipolar::capture {

class FrameQueue {
 public:
  explicit FrameQueue(std::size_t capacity) : capacity_(capacity) {}

  // Producer side. Returns false when a frame had to be dropped to make room.
  bool Push(Frame frame) {
    bool dropped = false;
    {
      std::lock_guard lock(mutex_);
      if (queue_.size() >= capacity_) {
        queue_.pop_front();
        ++dropped_;
        dropped = true;
      }
      queue_.push_back(std::move(frame));
    }
    ready_.notify_one();
    return !dropped;
  }

  // The producer reports a terminal condition (device lost, I/O error): every waiter and every
  // later Pop returns it once the queued frames are taken.
  void Fail(Status status) {
    {
      std::lock_guard lock(mutex_);
      failure_ = std::move(status);
    }
    ready_.notify_all();
  }

  Result<Frame> Pop(int timeout_ms) {
    std::unique_lock lock(mutex_);
    const bool ready = ready_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                                       [&] { return !queue_.empty() || failure_.has_value(); });
    if (!queue_.empty()) {
      Frame frame = std::move(queue_.front());
      queue_.pop_front();
      return frame;
    }
    if (failure_) return *failure_;
    (void)ready;
    return Status(ErrorCode::kTimeout, "no frame within " + std::to_string(timeout_ms) + " ms");
  }

  void Clear() {
    std::lock_guard lock(mutex_);
    queue_.clear();
    failure_.reset();
  }

  std::uint64_t dropped() const {
    std::lock_guard lock(mutex_);
    return dropped_;
  }

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<Frame> queue_;
  std::optional<Status> failure_;
  std::uint64_t dropped_ = 0;
};

}  // namespace omnipolar::capture
