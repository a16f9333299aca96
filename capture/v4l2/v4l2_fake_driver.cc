#include "capture/v4l2/v4l2_fake_driver.h"

#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>

namespace omnipolar::capture::testing {
namespace {

// Buffer i is mapped at offset i * kOffsetStride, the way vb2 hands out page-aligned cookies.
constexpr std::uint32_t kOffsetStride = 1u << 20;

class FakeHandle : public V4l2Device {
 public:
  explicit FakeHandle(std::shared_ptr<FakeV4l2Driver> driver) : driver_(std::move(driver)) {}
  ~FakeHandle() override { driver_->Closed(); }
  int Ioctl(unsigned long request, void* arg) override { return driver_->Ioctl(request, arg); }
  int Mmap(std::size_t length, std::uint32_t offset, void** address) override {
    return driver_->Mmap(length, offset, address);
  }
  int Munmap(void* address, std::size_t length) override {
    return driver_->Munmap(address, length);
  }
  int Poll(int timeout_ms, short* revents) override { return driver_->Poll(timeout_ms, revents); }

 private:
  std::shared_ptr<FakeV4l2Driver> driver_;
};

void CopyName(const std::string& from, __u8* to, std::size_t size) {
  std::memset(to, 0, size);
  std::memcpy(to, from.data(), std::min(from.size(), size - 1));
}

}  // namespace

FakeV4l2Driver::FakeV4l2Driver() : FakeV4l2Driver(Settings{}) {}

FakeV4l2Driver::FakeV4l2Driver(Settings settings) : settings_(std::move(settings)) {
  v4l2_pix_format initial = settings_.initial;
  if (initial.width == 0) {
    initial.width = 640;
    initial.height = 480;
    initial.pixelformat = settings_.formats.empty() ? V4L2_PIX_FMT_YUYV : settings_.formats.front();
  }
  format_ = Fit(initial);
  if (settings_.exposure_controls) {
    ControlState autoexp;
    autoexp.info.id = V4L2_CID_EXPOSURE_AUTO;
    autoexp.info.type = V4L2_CTRL_TYPE_MENU;
    autoexp.info.minimum = 0;
    autoexp.info.maximum = 3;
    autoexp.info.step = 1;
    autoexp.info.default_value = V4L2_EXPOSURE_APERTURE_PRIORITY;
    autoexp.value = V4L2_EXPOSURE_APERTURE_PRIORITY;
    controls_[V4L2_CID_EXPOSURE_AUTO] = autoexp;
    ControlState absolute;
    absolute.info.id = V4L2_CID_EXPOSURE_ABSOLUTE;
    absolute.info.type = V4L2_CTRL_TYPE_INTEGER;
    absolute.info.minimum = 3;
    absolute.info.maximum = 2047;
    absolute.info.step = 1;
    absolute.info.default_value = 166;
    absolute.value = 166;
    controls_[V4L2_CID_EXPOSURE_ABSOLUTE] = absolute;
  }
  if (settings_.gain_control) {
    ControlState gain;
    gain.info.id = V4L2_CID_GAIN;
    gain.info.type = V4L2_CTRL_TYPE_INTEGER;
    gain.info.minimum = 0;
    gain.info.maximum = 255;
    gain.info.step = 1;
    gain.info.default_value = 32;
    gain.value = 32;
    controls_[V4L2_CID_GAIN] = gain;
    ControlState autogain;
    autogain.info.id = V4L2_CID_AUTOGAIN;
    autogain.info.type = V4L2_CTRL_TYPE_BOOLEAN;
    autogain.info.minimum = 0;
    autogain.info.maximum = 1;
    autogain.info.step = 1;
    autogain.info.default_value = 1;
    autogain.value = 1;
    controls_[V4L2_CID_AUTOGAIN] = autogain;
  }
  if (!settings_.rates_hz.empty()) interval_ = {1, settings_.rates_hz.front()};
}

V4l2Opener FakeV4l2Driver::Opener(std::string path) {
  std::weak_ptr<FakeV4l2Driver> weak = weak_from_this();
  return [weak, path](const std::string& wanted) -> Result<std::unique_ptr<V4l2Device>> {
    std::shared_ptr<FakeV4l2Driver> driver = weak.lock();
    if (!driver || wanted != path) return OpenError(wanted, ENOENT);
    {
      std::lock_guard lock(driver->mutex_);
      if (driver->unplugged_) return OpenError(wanted, ENOENT);  // the node is gone
      ++driver->open_handles_;
    }
    return std::unique_ptr<V4l2Device>(new FakeHandle(driver));
  };
}

v4l2_pix_format FakeV4l2Driver::Fit(const v4l2_pix_format& wanted) const {
  v4l2_pix_format p{};
  auto fit = [&](std::uint32_t v, std::uint32_t hi, std::uint32_t step) {
    v = std::clamp(v, settings_.min_size, hi);
    return v / step * step;
  };
  p.width = fit(wanted.width, settings_.max_width, settings_.width_step);
  p.height = fit(wanted.height, settings_.max_height, settings_.height_step);
  p.pixelformat = wanted.pixelformat;
  p.field = V4L2_FIELD_NONE;
  p.colorspace = V4L2_COLORSPACE_SRGB;
  p.quantization = settings_.quantization;
  const std::uint32_t a = std::max(1u, settings_.row_alignment);
  if (p.pixelformat == V4L2_PIX_FMT_MJPEG || p.pixelformat == V4L2_PIX_FMT_JPEG) {
    p.bytesperline = 0;
    p.sizeimage = p.width * p.height * 2;  // the worst-case compressed size, as UVC reports
    p.colorspace = V4L2_COLORSPACE_JPEG;
  } else {
    const std::uint32_t bpp = p.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1;
    p.bytesperline = (p.width * bpp + a - 1) / a * a;
    p.sizeimage = p.bytesperline * p.height;
  }
  return p;
}

bool FakeV4l2Driver::ReadyLocked() const {
  if (!streaming_ || events_.empty()) return false;
  return events_.front().dqbuf_errno != 0 || !incoming_.empty();
}

void FakeV4l2Driver::FreeLocked() {
  buffers_.clear();
  incoming_.clear();
}

int FakeV4l2Driver::DequeueLocked(v4l2_buffer* b) {
  if (!streaming_) return EINVAL;
  if (!ReadyLocked()) return EAGAIN;
  Event e = std::move(events_.front());
  events_.pop_front();
  if (e.dqbuf_errno != 0) return e.dqbuf_errno;
  const std::uint32_t index = incoming_.front();
  incoming_.pop_front();
  Buffer& buf = buffers_[index];
  buf.queued = false;
  const std::size_t n = std::min(e.payload.size(), buf.memory.size());
  if (n > 0) std::memcpy(buf.memory.data(), e.payload.data(), n);
  next_sequence_ += e.sequence_skip;
  v4l2_buffer out{};
  out.index = index;
  out.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  out.memory = V4L2_MEMORY_MMAP;
  out.bytesused = e.bytesused ? std::min<std::uint32_t>(*e.bytesused, buf.memory.size())
                              : static_cast<std::uint32_t>(n);
  out.flags = e.flags | V4L2_BUF_FLAG_MAPPED |
              (e.monotonic_flag ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF
                                : V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN);
  out.field = V4L2_FIELD_NONE;
  if (e.timestamp) {
    out.timestamp = *e.timestamp;
  } else {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    out.timestamp.tv_sec = ts.tv_sec;
    out.timestamp.tv_usec = ts.tv_nsec / 1000;
  }
  out.sequence = next_sequence_++;
  out.m.offset = index * kOffsetStride;
  out.length = static_cast<std::uint32_t>(buf.memory.size());
  buf.last = out;
  *b = out;
  return 0;
}

int FakeV4l2Driver::Ioctl(unsigned long request, void* arg) {
  std::lock_guard lock(mutex_);
  calls_.push_back(V4l2IoctlName(request));
  if (unplugged_) return ENODEV;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      *cap = {};
      CopyName(settings_.driver, cap->driver, sizeof cap->driver);
      CopyName(settings_.card, cap->card, sizeof cap->card);
      CopyName("usb-0000:00:14.0-1", cap->bus_info, sizeof cap->bus_info);
      cap->version = 0x060100;
      cap->device_caps = settings_.device_caps;
      cap->capabilities = settings_.device_caps | V4L2_CAP_DEVICE_CAPS | V4L2_CAP_META_CAPTURE;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index >= settings_.formats.size()) {
        return EINVAL;
      }
      const std::uint32_t index = f->index;
      *f = {};
      f->index = index;
      f->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      f->pixelformat = settings_.formats[index];
      if (f->pixelformat == V4L2_PIX_FMT_MJPEG) f->flags = V4L2_FMT_FLAG_COMPRESSED;
      CopyName(FourccName(f->pixelformat), f->description, sizeof f->description);
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return EINVAL;
      f->fmt.pix = format_;
      return 0;
    }
    case VIDIOC_TRY_FMT:
    case VIDIOC_S_FMT: {
      if (request == VIDIOC_TRY_FMT && !settings_.try_fmt) return ENOTTY;
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return EINVAL;
      const auto& fmts = settings_.formats;
      if (std::find(fmts.begin(), fmts.end(), f->fmt.pix.pixelformat) == fmts.end()) {
        return EINVAL;
      }
      if (request == VIDIOC_S_FMT && (!buffers_.empty() || streaming_)) return EBUSY;
      f->fmt.pix = Fit(f->fmt.pix);
      if (request == VIDIOC_S_FMT) format_ = f->fmt.pix;
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* e = static_cast<v4l2_frmivalenum*>(arg);
      v4l2_pix_format p{};
      p.width = e->width;
      p.height = e->height;
      p.pixelformat = e->pixel_format;
      const v4l2_pix_format fitted = Fit(p);
      const auto& fmts = settings_.formats;
      if (std::find(fmts.begin(), fmts.end(), e->pixel_format) == fmts.end() ||
          fitted.width != e->width || fitted.height != e->height ||
          e->index >= settings_.rates_hz.size()) {
        return EINVAL;
      }
      e->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      e->discrete = {1, settings_.rates_hz[e->index]};
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return EINVAL;
      if (request == VIDIOC_S_PARM && settings_.timeperframe && !settings_.rates_hz.empty()) {
        // Like uvcvideo: the nearest listed interval.
        const v4l2_fract want = p->parm.capture.timeperframe;
        const double hz = want.numerator ? double(want.denominator) / want.numerator : 1e9;
        std::uint32_t best = settings_.rates_hz.front();
        for (std::uint32_t r : settings_.rates_hz) {
          if (std::abs(r - hz) < std::abs(best - hz)) best = r;
        }
        interval_ = {1, best};
      }
      p->parm.capture = {};
      if (settings_.timeperframe) {
        p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        p->parm.capture.timeperframe = interval_;
      }
      p->parm.capture.readbuffers = 0;
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* q = static_cast<v4l2_queryctrl*>(arg);
      auto it = controls_.find(q->id);
      if (it == controls_.end()) return EINVAL;
      *q = it->second.info;
      return 0;
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      auto it = controls_.find(c->id);
      if (it == controls_.end()) return EINVAL;
      if (request == VIDIOC_G_CTRL) {
        c->value = it->second.value;
        return 0;
      }
      if (c->value < it->second.info.minimum || c->value > it->second.info.maximum) {
        return ERANGE;
      }
      if (c->id == V4L2_CID_EXPOSURE_ABSOLUTE &&
          controls_[V4L2_CID_EXPOSURE_AUTO].value != V4L2_EXPOSURE_MANUAL) {
        return EACCES;  // the camera refuses a manual exposure while auto exposure runs
      }
      if (c->id == V4L2_CID_GAIN && controls_.count(V4L2_CID_AUTOGAIN) &&
          controls_[V4L2_CID_AUTOGAIN].value != 0) {
        return EACCES;
      }
      it->second.value = c->value;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP) return EINVAL;
      if (streaming_) return EBUSY;
      for (const Buffer& b : buffers_) {
        if (b.maps > 0) return EBUSY;  // vb2: memory in use, cannot free
      }
      FreeLocked();
      r->count = std::min(r->count, settings_.max_buffers);
      buffers_.resize(r->count);
      for (Buffer& b : buffers_) b.memory.assign(format_.sizeimage, 0);
      r->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= buffers_.size()) return EINVAL;
      const std::uint32_t index = b->index;
      *b = {};
      b->index = index;
      b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b->memory = V4L2_MEMORY_MMAP;
      b->m.offset = index * kOffsetStride;
      b->length = static_cast<std::uint32_t>(buffers_[index].memory.size());
      b->flags = (buffers_[index].maps ? V4L2_BUF_FLAG_MAPPED : 0) |
                 (buffers_[index].queued ? V4L2_BUF_FLAG_QUEUED : 0);
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
          b->index >= buffers_.size() || buffers_[b->index].queued) {
        return EINVAL;
      }
      buffers_[b->index].queued = true;
      incoming_.push_back(b->index);
      changed_.notify_all();
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) return EINVAL;
      return DequeueLocked(b);
    }
    case VIDIOC_STREAMON: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffers_.empty()) {
        return EINVAL;
      }
      streaming_ = true;
      next_sequence_ = 0;
      changed_.notify_all();
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return EINVAL;
      streaming_ = false;
      incoming_.clear();  // every buffer returns to the application
      for (Buffer& b : buffers_) b.queued = false;
      changed_.notify_all();
      return 0;
    }
    default:
      return ENOTTY;
  }
}

int FakeV4l2Driver::Mmap(std::size_t length, std::uint32_t offset, void** address) {
  std::lock_guard lock(mutex_);
  calls_.push_back("mmap");
  if (unplugged_) return ENODEV;
  const std::uint32_t index = offset / kOffsetStride;
  if (offset % kOffsetStride != 0 || index >= buffers_.size() ||
      length > buffers_[index].memory.size()) {
    return EINVAL;
  }
  ++buffers_[index].maps;
  *address = buffers_[index].memory.data();
  return 0;
}

int FakeV4l2Driver::Munmap(void* address, std::size_t) {
  std::lock_guard lock(mutex_);
  calls_.push_back("munmap");
  for (Buffer& b : buffers_) {
    if (b.memory.data() == address && b.maps > 0) {
      --b.maps;
      return 0;
    }
  }
  return EINVAL;
}

int FakeV4l2Driver::Poll(int timeout_ms, short* revents) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                    [&] { return unplugged_ || !streaming_ || ReadyLocked(); });
  if (unplugged_) {
    *revents = POLLERR | POLLHUP | POLLPRI;  // v4l2_poll on an unregistered device
  } else if (!streaming_) {
    *revents = POLLERR;  // vb2_core_poll: not streaming
  } else {
    *revents = ReadyLocked() ? (POLLIN | POLLRDNORM) : 0;
  }
  return 0;
}

void FakeV4l2Driver::Closed() {
  std::lock_guard lock(mutex_);
  --open_handles_;
  // Closing the file handle that owns the queue stops streaming and frees the buffers (the
  // memory of a buffer still mapped stays valid here, as the kernel keeps it until munmap).
  streaming_ = false;
  incoming_.clear();
  bool mapped = false;
  for (const Buffer& b : buffers_) mapped = mapped || b.maps > 0;
  if (!mapped) FreeLocked();
}

void FakeV4l2Driver::Push(Event event) {
  {
    std::lock_guard lock(mutex_);
    events_.push_back(std::move(event));
  }
  changed_.notify_all();
}

void FakeV4l2Driver::Unplug() {
  {
    std::lock_guard lock(mutex_);
    unplugged_ = true;
  }
  changed_.notify_all();
}

void FakeV4l2Driver::Replug() {
  std::lock_guard lock(mutex_);
  unplugged_ = false;
  streaming_ = false;
  events_.clear();
  incoming_.clear();
  bool mapped = false;
  for (const Buffer& b : buffers_) mapped = mapped || b.maps > 0;
  if (!mapped) FreeLocked();
}

std::vector<std::string> FakeV4l2Driver::calls() const {
  std::lock_guard lock(mutex_);
  return calls_;
}

void FakeV4l2Driver::ClearCalls() {
  std::lock_guard lock(mutex_);
  calls_.clear();
}

int FakeV4l2Driver::open_handles() const {
  std::lock_guard lock(mutex_);
  return open_handles_;
}

int FakeV4l2Driver::mapped_buffers() const {
  std::lock_guard lock(mutex_);
  int n = 0;
  for (const Buffer& b : buffers_) n += b.maps;
  return n;
}

std::uint32_t FakeV4l2Driver::allocated_buffers() const {
  std::lock_guard lock(mutex_);
  return static_cast<std::uint32_t>(buffers_.size());
}

std::size_t FakeV4l2Driver::queued_buffers() const {
  std::lock_guard lock(mutex_);
  return incoming_.size();
}

bool FakeV4l2Driver::streaming() const {
  std::lock_guard lock(mutex_);
  return streaming_;
}

std::size_t FakeV4l2Driver::pending_events() const {
  std::lock_guard lock(mutex_);
  return events_.size();
}

std::int32_t FakeV4l2Driver::control(std::uint32_t id) const {
  std::lock_guard lock(mutex_);
  auto it = controls_.find(id);
  return it == controls_.end() ? -1 : it->second.value;
}

v4l2_pix_format FakeV4l2Driver::format() const {
  std::lock_guard lock(mutex_);
  return format_;
}

v4l2_fract FakeV4l2Driver::interval() const {
  std::lock_guard lock(mutex_);
  return interval_;
}

}  // namespace omnipolar::capture::testing
