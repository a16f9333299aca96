// TESTS ONLY. A test double of a V4L2 capture driver at the V4l2Device boundary.
//
// It is a double because no real V4L2 peer can run on the development and CI machines: there
// is no camera, and neither vivid, v4l2loopback nor CUSE is available (docs/design.md §4). It
// speaks the real linux/videodev2.h structures and ioctl numbers and plays the sequence as a
// vb2-based driver such as uvcvideo does: QUERYCAP, ENUM_FMT, G/S/TRY_FMT (sizes rounded to
// what the "sensor" allows, rows padded, EINVAL for a format it does not have, as older drivers
// answer), ENUM_FRAMEINTERVALS, G/S_PARM (the nearest listed interval), QUERYCTRL, G/S_CTRL,
// REQBUFS (EBUSY while buffers are mapped or streaming), QUERYBUF, buffers in memory it owns
// handed out through Mmap, QBUF/DQBUF (EINVAL for a buffer the application does not own, EAGAIN
// when none is done), STREAMON/OFF, poll. Unplug() makes it behave as an unregistered video
// device: ENODEV from every ioctl, POLLERR | POLLHUP | POLLPRI from poll.
//
// Frames are scripted: each Push()ed Event is what the next filled buffer holds (or an errno
// that the next VIDIOC_DQBUF answers). Threading: every method is thread-safe; Poll waits on a
// condition variable, so a test can Push or Unplug from another thread while the backend waits.
#pragma once

#include <linux/videodev2.h>
#include <sys/time.h>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "capture/v4l2/v4l2_device.h"

namespace omnipolar::capture::testing {

class FakeV4l2Driver : public std::enable_shared_from_this<FakeV4l2Driver> {
 public:
  struct Settings {
    std::string card = "Fake UVC Camera";
    std::string driver = "uvcvideo";
    std::uint32_t device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
    std::vector<std::uint32_t> formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
    // The sensor's sizes: [min, max], width a multiple of width_step, height of height_step.
    std::uint32_t min_size = 16, max_width = 1280, max_height = 960;
    std::uint32_t width_step = 16, height_step = 2;
    std::uint32_t row_alignment = 64;  // bytesperline is padded to a multiple of this
    v4l2_pix_format initial{};         // G_FMT before any S_FMT; set by the constructor
    std::uint32_t quantization = V4L2_QUANTIZATION_DEFAULT;
    bool try_fmt = true;  // false: VIDIOC_TRY_FMT answers ENOTTY
    bool timeperframe = true;
    std::vector<std::uint32_t> rates_hz = {30, 15, 5};  // discrete intervals 1/rate
    bool exposure_controls = true;  // EXPOSURE_AUTO, EXPOSURE_ABSOLUTE (3..2047 x 100 us)
    bool gain_control = true;       // GAIN 0..255 step 1, AUTOGAIN
    std::uint32_t max_buffers = 32;
  };

  struct Event {
    std::vector<std::uint8_t> payload;       // copied into the buffer
    std::optional<std::uint32_t> bytesused;  // default: payload size (capped to the buffer)
    std::uint32_t flags = 0;                 // e.g. V4L2_BUF_FLAG_ERROR
    int dqbuf_errno = 0;                     // non-zero: VIDIOC_DQBUF fails with it, no buffer
    std::uint32_t sequence_skip = 0;         // frames the driver dropped before this one
    std::optional<timeval> timestamp;        // default: CLOCK_MONOTONIC at DQBUF
    bool monotonic_flag = true;              // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, else UNKNOWN
  };

  FakeV4l2Driver();
  explicit FakeV4l2Driver(Settings settings);

  // An opener for V4l2Backend: `path` opens this driver, any other path fails with ENOENT.
  V4l2Opener Opener(std::string path = "/dev/video0");

  void Push(Event event);
  void Unplug();
  void Replug();

  // Observations.
  std::vector<std::string> calls() const;  // ioctl names, "mmap", "munmap", in order
  void ClearCalls();
  int open_handles() const;
  int mapped_buffers() const;
  std::uint32_t allocated_buffers() const;
  std::size_t queued_buffers() const;  // in the driver's incoming queue
  bool streaming() const;
  std::size_t pending_events() const;
  std::int32_t control(std::uint32_t id) const;
  v4l2_pix_format format() const;
  v4l2_fract interval() const;

  // Used by the handles.
  int Ioctl(unsigned long request, void* arg);
  int Mmap(std::size_t length, std::uint32_t offset, void** address);
  int Munmap(void* address, std::size_t length);
  int Poll(int timeout_ms, short* revents);
  void Closed();

 private:
  struct Buffer {
    std::vector<std::uint8_t> memory;
    bool queued = false;  // owned by the driver (incoming queue)
    int maps = 0;
    v4l2_buffer last{};  // as last dequeued
  };
  struct ControlState {
    v4l2_queryctrl info{};
    std::int32_t value = 0;
  };

  v4l2_pix_format Fit(const v4l2_pix_format& wanted) const;
  bool ReadyLocked() const;
  int DequeueLocked(v4l2_buffer* b);
  void FreeLocked();

  Settings settings_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool unplugged_ = false;
  int open_handles_ = 0;
  std::vector<std::string> calls_;
  v4l2_pix_format format_{};
  v4l2_fract interval_{1, 30};
  std::map<std::uint32_t, ControlState> controls_;
  std::vector<Buffer> buffers_;
  std::deque<std::uint32_t> incoming_;
  std::deque<Event> events_;
  bool streaming_ = false;
  std::uint32_t next_sequence_ = 0;
};

}  // namespace omnipolar::capture::testing
