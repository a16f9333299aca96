#include "capture/v4l2/v4l2_streaming.h"

#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "capture/v4l2/v4l2_decode.h"

namespace omnipolar::capture {
namespace {

constexpr std::uint32_t kCaptureType = V4L2_BUF_TYPE_VIDEO_CAPTURE;

std::string ErrnoText(int error) { return std::strerror(error); }

}  // namespace

V4l2Stream::V4l2Stream(std::string uri, std::string path)
    : uri_(std::move(uri)), path_(std::move(path)) {}

void V4l2Stream::ReleaseBuffers() {
  for (Buffer& b : buffers_) {
    if (b.address != nullptr) dev_->Munmap(b.address, b.length);
  }
  const bool had_buffers = !buffers_.empty();
  buffers_.clear();
  if (had_buffers) {
    v4l2_requestbuffers r{};
    r.type = kCaptureType;
    r.memory = V4L2_MEMORY_MMAP;
    r.count = 0;
    dev_->Ioctl(VIDIOC_REQBUFS, &r);
  }
}

int V4l2Stream::Queue(std::uint32_t index) {
  v4l2_buffer b{};
  b.type = kCaptureType;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  return dev_->Ioctl(VIDIOC_QBUF, &b);
}

Status V4l2Stream::Start(const V4l2Format& format, int buffer_count) {
  format_ = format;
  v4l2_requestbuffers r{};
  r.type = kCaptureType;
  r.memory = V4L2_MEMORY_MMAP;
  r.count = static_cast<std::uint32_t>(buffer_count);
  if (const int e = dev_->Ioctl(VIDIOC_REQBUFS, &r); e != 0) {
    if (e == EINVAL) {
      return Status(ErrorCode::kUnsupported, "VIDIOC_REQBUFS: the driver has no mmap streaming");
    }
    return V4l2IoctlStatus(VIDIOC_REQBUFS, e);
  }
  if (r.count < 2) {
    buffers_.resize(r.count);
    ReleaseBuffers();
    return Status(ErrorCode::kIoError, "VIDIOC_REQBUFS granted " + std::to_string(r.count) +
                                           " buffers_; streaming needs at least 2");
  }
  buffers_.resize(r.count);
  for (std::uint32_t i = 0; i < r.count; ++i) {
    v4l2_buffer b{};
    b.type = kCaptureType;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    int e = dev_->Ioctl(VIDIOC_QUERYBUF, &b);
    Status failed;
    if (e != 0) {
      failed = V4l2IoctlStatus(VIDIOC_QUERYBUF, e, "buffer " + std::to_string(i));
    } else if ((e = dev_->Mmap(b.length, b.m.offset, &buffers_[i].address)) != 0) {
      failed = Status(e == ENODEV ? ErrorCode::kDeviceLost : ErrorCode::kIoError,
                      "mmap of buffer " + std::to_string(i) + " failed: " + ErrnoText(e));
    } else {
      buffers_[i].length = b.length;
    }
    if (!failed.ok()) {
      ReleaseBuffers();
      return failed;
    }
  }
  for (std::uint32_t i = 0; i < r.count; ++i) {
    if (const int e = Queue(i); e != 0) {
      ReleaseBuffers();
      return V4l2IoctlStatus(VIDIOC_QBUF, e, "buffer " + std::to_string(i));
    }
  }
  int type = kCaptureType;
  if (const int e = dev_->Ioctl(VIDIOC_STREAMON, &type); e != 0) {
    ReleaseBuffers();
    return V4l2IoctlStatus(VIDIOC_STREAMON, e);
  }
  first_sequence_.reset();
  deferred_.reset();
  return Status::Ok();
}

Status V4l2Stream::Stop() {
  int type = kCaptureType;
  const int e = dev_->Ioctl(VIDIOC_STREAMOFF, &type);
  ReleaseBuffers();
  deferred_.reset();
  if (e != 0 && e != ENODEV) return V4l2IoctlStatus(VIDIOC_STREAMOFF, e);
  return Status::Ok();
}

Status V4l2Stream::StreamError(short revents) {
  v4l2_capability cap{};
  const int e = dev_->Ioctl(VIDIOC_QUERYCAP, &cap);
  if (e == ENODEV || (revents & POLLNVAL)) {
    return Status(ErrorCode::kDeviceLost, path_ + " is gone (poll reported " +
                                              ((revents & POLLHUP) ? "POLLHUP" : "POLLERR") +
                                              ", VIDIOC_QUERYCAP: " + ErrnoText(e ? e : ENODEV) +
                                              ")");
  }
  return Status(ErrorCode::kIoError,
                "poll reported POLLERR while " + path_ +
                    " is still present: the driver stopped the stream (Stop and Start again)");
}

Result<Frame> V4l2Stream::Take(const v4l2_buffer& b) {
  if (!first_sequence_) {
    first_sequence_ = b.sequence;
  } else {
    const std::uint32_t step = b.sequence - last_sequence_;  // wraps like the driver's counter
    if (step > 1 && step < 0x80000000u) underruns_ += step - 1;
  }
  last_sequence_ = b.sequence;

  auto fail = [&](const std::string& why) -> Status {
    ++failures_;
    return Status(ErrorCode::kIoError, why);
  };
  if (b.flags & V4L2_BUF_FLAG_ERROR) return fail("V4L2_BUF_FLAG_ERROR (corrupt frame)");
  const v4l2_pix_format& pix = format_.pix;
  const Buffer& buffer = buffers_[b.index];
  const std::size_t used = std::min<std::size_t>(b.bytesused, buffer.length);
  const auto* data = static_cast<const std::uint8_t*>(buffer.address);
  const int width = static_cast<int>(pix.width), height = static_cast<int>(pix.height);
  Frame frame;
  if (IsV4l2Jpeg(pix.pixelformat)) {
    if (used == 0) return fail("empty MJPEG frame");
    Result<Frame> decoded = DecodeMjpeg(data, used, width, height, format_.out);
    if (!decoded.ok()) return fail(decoded.status().message());
    frame = std::move(decoded.value());
  } else {
    const std::size_t pixel_bytes = pix.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1;
    const std::size_t needed =
        static_cast<std::size_t>(pix.bytesperline) * (pix.height - 1) + pixel_bytes * pix.width;
    if (used < needed) {
      return fail("short frame: " + std::to_string(used) + " of " + std::to_string(needed) +
                  " bytes");
    }
    frame = pix.pixelformat == V4L2_PIX_FMT_YUYV
                ? DecodeYuyv(data, pix.bytesperline, width, height, format_.range, format_.out)
                : DecodeGrey(data, pix.bytesperline, width, height);
  }
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    frame.timestamp_ns = static_cast<std::int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                         static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000;
  } else {
    frame.timestamp_ns = MonotonicNowNs();
  }
  frame.sequence = b.sequence - *first_sequence_;
  frame.device_id = uri_;
  frame.complete = true;
  frame.exposure_us = format_.exposure_us;
  frame.gain_db = format_.gain_db;
  return frame;
}

Result<Frame> V4l2Stream::Wait(int timeout_ms) {
  if (deferred_) {
    Status s = *deferred_;
    deferred_.reset();
    return s;
  }
  using Clock = std::chrono::steady_clock;
  const Clock::time_point deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
    short revents = 0;
    if (const int e =
            dev_->Poll(static_cast<int>(std::max<std::int64_t>(0, left.count())), &revents);
        e != 0) {
      if (e == ENODEV) return Status(ErrorCode::kDeviceLost, "poll: " + ErrnoText(e));
      return Status(ErrorCode::kIoError, "poll failed: " + ErrnoText(e));
    }
    if (revents == 0) {
      if (Clock::now() < deadline) continue;
      return Status(ErrorCode::kTimeout,
                    "no frame from " + path_ + " within " + std::to_string(timeout_ms) + " ms");
    }
    v4l2_buffer b{};
    b.type = kCaptureType;
    b.memory = V4L2_MEMORY_MMAP;
    const int e = dev_->Ioctl(VIDIOC_DQBUF, &b);
    if (e == EAGAIN) {
      if (revents & (POLLERR | POLLHUP | POLLNVAL)) return StreamError(revents);
      continue;  // woken without a buffer: wait again
    }
    if (e == EIO) {
      ++failures_;
      return Status(ErrorCode::kIoError,
                    "VIDIOC_DQBUF failed with EIO: a frame was lost to a device error");
    }
    if (e != 0) return V4l2IoctlStatus(VIDIOC_DQBUF, e);
    if (b.index >= buffers_.size()) {
      return Status(ErrorCode::kIoError, "VIDIOC_DQBUF returned buffer " + std::to_string(b.index) +
                                             " of " + std::to_string(buffers_.size()));
    }
    Result<Frame> frame = Take(b);
    if (const int q = Queue(b.index); q != 0) {
      Status s = V4l2IoctlStatus(VIDIOC_QBUF, q, "buffer " + std::to_string(b.index));
      if (!frame.ok()) return s;
      deferred_ = s;  // deliver the good frame now, the failure on the next call
      return frame;
    }
    if (frame.ok()) return frame;
    // A failed frame (counted in Take): keep waiting for a good one until the deadline.
  }
}

}  // namespace omnipolar::capture
