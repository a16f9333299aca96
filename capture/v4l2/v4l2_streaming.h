// The streaming half of the v4l2 backend: mmap buffers (VIDIOC_REQBUFS, VIDIOC_QUERYBUF, mmap,
// VIDIOC_QBUF), VIDIOC_STREAMON / STREAMOFF, and WaitFrame's poll, dequeue, decode and requeue,
// with the frame, timestamp and failure rules of v4l2_backend.h.
//
// Threading: one thread at a time (the Backend's owner thread).
#pragma once

#include <linux/videodev2.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "capture/frame.h"
#include "capture/status.h"
#include "capture/v4l2/v4l2_device.h"
#include "capture/v4l2/v4l2_negotiation.h"

namespace omnipolar::capture {

class V4l2Stream {
 public:
  // uri: the frames' device_id; path: the node, for messages.
  V4l2Stream(std::string uri, std::string path);

  // The device to stream from, borrowed: it must outlive the buffers (ReleaseBuffers first).
  void set_device(V4l2Device* dev) { dev_ = dev; }

  // Requests buffer_count buffers (the driver may grant another count; at least 2 are needed),
  // maps and queues them and starts the stream, frames laid out as `format`. On failure no
  // buffer stays allocated.
  Status Start(const V4l2Format& format, int buffer_count);
  Status Stop();
  // Unmaps every buffer and frees them in the driver (errors ignored: this is cleanup, and
  // after an unplug the driver answers ENODEV to everything).
  void ReleaseBuffers();
  // The next good frame within timeout_ms; a failed frame is counted and the wait goes on.
  Result<Frame> Wait(int timeout_ms);

  // Counted since construction, across Start / Stop and devices.
  std::uint64_t failures() const { return failures_; }
  std::uint64_t underruns() const { return underruns_; }

 private:
  struct Buffer {
    void* address = nullptr;
    std::size_t length = 0;
  };

  int Queue(std::uint32_t index);
  // POLLERR / POLLHUP and no buffer: the device is gone, or the driver put the stream in its
  // error state (vb2 answers POLLERR after vb2_queue_error).
  Status StreamError(short revents);
  // One dequeued buffer into a frame, or a failure (counted) when it must not be delivered.
  Result<Frame> Take(const v4l2_buffer& b);

  std::string uri_;
  std::string path_;
  V4l2Device* dev_ = nullptr;
  V4l2Format format_;
  std::vector<Buffer> buffers_;
  std::optional<std::uint32_t> first_sequence_;
  std::uint32_t last_sequence_ = 0;
  std::optional<Status> deferred_;  // a failure seen after a frame was already taken
  std::uint64_t failures_ = 0, underruns_ = 0;
};

}  // namespace omnipolar::capture
