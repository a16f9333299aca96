#include "capture/v4l2/v4l2_backend.h"

#include <linux/videodev2.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>
#include <sstream>

#include "capture/v4l2/v4l2_decode.h"

namespace omnipolar::capture {
namespace {

constexpr std::uint32_t kCaptureType = V4L2_BUF_TYPE_VIDEO_CAPTURE;
// Bounds on driver answers the backend loops over, so that a broken driver cannot hang it.
constexpr std::uint32_t kMaxEnumerated = 256;

bool IsJpeg(std::uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG;
}

// Whether the backend can turn device format `fourcc` into `out`.
bool Decodes(std::uint32_t fourcc, PixelFormat out) {
  if (out != PixelFormat::kMono8 && out != PixelFormat::kRGB8) return false;
  if (fourcc == V4L2_PIX_FMT_GREY) return out == PixelFormat::kMono8;
  return fourcc == V4L2_PIX_FMT_YUYV || IsJpeg(fourcc);
}

std::vector<std::uint32_t> Preference(PixelFormat out) {
  if (out == PixelFormat::kMono8) {
    return {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG};
  }
  return {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG};
}

std::string ErrnoText(int error) { return std::strerror(error); }

// An ioctl failure as a Status: ENODEV means the device went away.
Status IoctlStatus(unsigned long request, int error, const std::string& detail = "") {
  std::string message = V4l2IoctlName(request) + (detail.empty() ? "" : " " + detail) +
                        " failed: " + ErrnoText(error);
  if (error == ENODEV) return Status(ErrorCode::kDeviceLost, message + " (device unplugged?)");
  return Status(ErrorCode::kIoError, message);
}

// The capabilities of the node that was opened (device_caps when the driver fills them).
std::uint32_t NodeCaps(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

std::string CString(const __u8* text, std::size_t size) {
  const char* s = reinterpret_cast<const char*>(text);
  return std::string(s, strnlen(s, size));
}

// Why a node is not a device the backend can stream from; empty when it is.
std::string CaptureProblem(const v4l2_capability& cap) {
  const std::uint32_t caps = NodeCaps(cap);
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) {
      return "is a multi-planar capture device, which the v4l2 backend does not support";
    }
    return "is not a video capture device (a metadata, output or codec node?)";
  }
  if (!(caps & V4L2_CAP_STREAMING)) return "has no streaming I/O (read() only)";
  return {};
}

struct Control {
  bool present = false;
  std::int32_t minimum = 0, maximum = 0, step = 1;
};

Control QueryControl(V4l2Device& dev, std::uint32_t id) {
  v4l2_queryctrl q{};
  q.id = id;
  Control c;
  if (dev.Ioctl(VIDIOC_QUERYCTRL, &q) != 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED)) return c;
  c.present = true;
  c.minimum = q.minimum;
  c.maximum = q.maximum;
  c.step = std::max<std::int32_t>(q.step, 1);
  return c;
}

// Clamps and steps `value` into the control's range.
std::int32_t Fit(const Control& c, long long value) {
  long long v = std::clamp<long long>(value, c.minimum, c.maximum);
  v = c.minimum + (v - c.minimum + c.step / 2) / c.step * c.step;
  if (v > c.maximum) v -= c.step;
  return static_cast<std::int32_t>(v);
}

double RateHz(const v4l2_fract& interval) {
  return interval.numerator == 0 ? 0.0
                                 : static_cast<double>(interval.denominator) / interval.numerator;
}

}  // namespace

struct V4l2Backend::Impl {
  struct Buffer {
    void* address = nullptr;
    std::size_t length = 0;
  };

  // What a configuration turns into on the device.
  struct Plan {
    v4l2_pix_format pix{};               // the driver's TRY_FMT answer
    std::optional<v4l2_fract> interval;  // for VIDIOC_S_PARM
    std::optional<std::int32_t> exposure_units;
    std::optional<std::int32_t> gain_raw;
  };

  std::string uri;
  V4l2Options options;
  V4l2Opener opener;
  std::unique_ptr<V4l2Device> dev;

  // Known after Open.
  std::string card, driver;
  std::vector<std::uint32_t> formats;
  v4l2_pix_format current{};
  bool timeperframe = false;
  Control exposure_auto, exposure_absolute, gain, autogain;

  // Known after Configure.
  bool applied = false;
  v4l2_pix_format pix{};
  PixelFormat out = PixelFormat::kMono8;
  YuvRange range = YuvRange::kLimited;
  double exposure_us = 0.0, gain_value = 0.0;

  // Streaming.
  std::vector<Buffer> buffers;
  std::optional<std::uint32_t> first_sequence;
  std::uint32_t last_sequence = 0;
  std::optional<Status> deferred;  // a failure seen after a frame was already taken
  std::uint64_t failures = 0, underruns = 0;

  std::string FormatList() const {
    std::string list;
    for (std::uint32_t f : formats) list += (list.empty() ? "" : ", ") + FourccName(f);
    return list.empty() ? "none" : list;
  }

  bool Enumerates(std::uint32_t fourcc) const {
    return std::find(formats.begin(), formats.end(), fourcc) != formats.end();
  }

  // The frame intervals the driver lists for a format and size: discrete values, or a
  // [min, max] range with a step (stepwise / continuous). Empty when it lists none.
  struct Intervals {
    std::vector<v4l2_fract> discrete;
    std::optional<v4l2_frmival_stepwise> stepwise;
  };
  Intervals ListIntervals(const v4l2_pix_format& p) const {
    Intervals out;
    for (std::uint32_t i = 0; i < kMaxEnumerated; ++i) {
      v4l2_frmivalenum e{};
      e.index = i;
      e.pixel_format = p.pixelformat;
      e.width = p.width;
      e.height = p.height;
      if (dev->Ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &e) != 0) break;
      if (e.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
        if (e.discrete.numerator != 0 && e.discrete.denominator != 0) {
          out.discrete.push_back(e.discrete);
        }
      } else {
        out.stepwise = e.stepwise;
        break;
      }
    }
    return out;
  }

  // Tries the format: fills plan->pix with the driver's answer. Returns 0 or the errno.
  int TryFormat(std::uint32_t fourcc, int width, int height, v4l2_pix_format* answer) const {
    v4l2_format f{};
    f.type = kCaptureType;
    f.fmt.pix.width = static_cast<std::uint32_t>(width);
    f.fmt.pix.height = static_cast<std::uint32_t>(height);
    f.fmt.pix.pixelformat = fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    const int e = dev->Ioctl(VIDIOC_TRY_FMT, &f);
    if (e == ENOTTY) {
      // VIDIOC_TRY_FMT is optional for old drivers: take the request as the prediction;
      // ApplyConfig's S_FMT answer is then checked against it.
      *answer = f.fmt.pix;
      return 0;
    }
    if (e == 0) *answer = f.fmt.pix;
    return e;
  }

  void PlanFormat(const CaptureConfig& req, Negotiation* n, Plan* plan) const {
    std::vector<std::uint32_t> candidates;
    if (options.fourcc != 0) {
      if (!Decodes(options.fourcc, req.pixel_format)) {
        Refuse(n, "device format " + FourccName(options.fourcc) +
                      " (fourcc= in the URI) cannot "
                      "give " +
                      std::string(PixelFormatName(req.pixel_format)));
        return;
      }
      candidates.push_back(options.fourcc);
    } else {
      for (std::uint32_t f : Preference(req.pixel_format)) {
        if (Enumerates(f)) candidates.push_back(f);
      }
      if (candidates.empty()) {
        Refuse(n, "the device offers " + FormatList() + "; none gives " +
                      std::string(PixelFormatName(req.pixel_format)) +
                      " (the v4l2 backend decodes GREY, YUYV and MJPG)");
        return;
      }
    }
    const int width = req.width > 0 ? req.width : static_cast<int>(current.width);
    const int height = req.height > 0 ? req.height : static_cast<int>(current.height);
    std::vector<std::string> refusals;
    for (std::uint32_t fourcc : candidates) {
      v4l2_pix_format answer{};
      const int e = TryFormat(fourcc, width, height, &answer);
      if (e != 0) {
        refusals.push_back("VIDIOC_TRY_FMT " + FourccName(fourcc) + " " + std::to_string(width) +
                           "x" + std::to_string(height) + " refused: " + ErrnoText(e));
        continue;
      }
      if (!Decodes(answer.pixelformat, req.pixel_format)) {
        refusals.push_back("the driver answered " + FourccName(fourcc) + " with " +
                           FourccName(answer.pixelformat) + ", which cannot give " +
                           std::string(PixelFormatName(req.pixel_format)));
        continue;
      }
      if (answer.field != V4L2_FIELD_NONE && answer.field != V4L2_FIELD_ANY) {
        refusals.push_back(FourccName(fourcc) + " is interlaced (field " +
                           std::to_string(answer.field) + "), which is not supported");
        continue;
      }
      if (answer.width == 0 || answer.height == 0) {
        refusals.push_back("the driver answered " + FourccName(fourcc) + " with an empty size");
        continue;
      }
      if (answer.pixelformat != fourcc) {
        Adjust(n, "device format " + FourccName(fourcc) + " -> " + FourccName(answer.pixelformat) +
                      " (driver)");
      }
      if (req.width > 0 && static_cast<int>(answer.width) != req.width) {
        Adjust(n, "width " + std::to_string(req.width) + " -> " + std::to_string(answer.width) +
                      " (driver)");
      }
      if (req.height > 0 && static_cast<int>(answer.height) != req.height) {
        Adjust(n, "height " + std::to_string(req.height) + " -> " + std::to_string(answer.height) +
                      " (driver)");
      }
      plan->pix = answer;
      n->config.width = static_cast<int>(answer.width);
      n->config.height = static_cast<int>(answer.height);
      return;
    }
    std::string reasons;
    for (const std::string& r : refusals) reasons += (reasons.empty() ? "" : "; ") + r;
    Refuse(n, reasons);
  }

  void PlanFrameRate(const CaptureConfig& req, Negotiation* n, Plan* plan) const {
    const double wanted = req.frame_rate_hz;
    if (!timeperframe) {
      if (wanted > 0) {
        Adjust(n, "frame_rate_hz " + std::to_string(wanted) +
                      " -> 0: the device has no frame rate control (no V4L2_CAP_TIMEPERFRAME)");
        n->config.frame_rate_hz = 0.0;
      }
      return;
    }
    const Intervals listed = ListIntervals(plan->pix);
    std::optional<v4l2_fract> chosen;
    if (!listed.discrete.empty()) {
      // The nearest rate; 0 asks for the fastest.
      for (const v4l2_fract& f : listed.discrete) {
        const double rate = RateHz(f);
        if (!chosen) {
          chosen = f;
        } else if (wanted > 0 ? std::abs(rate - wanted) < std::abs(RateHz(*chosen) - wanted)
                              : rate > RateHz(*chosen)) {
          chosen = f;
        }
      }
    } else if (listed.stepwise) {
      const v4l2_frmival_stepwise& s = *listed.stepwise;
      const double lo = static_cast<double>(s.min.numerator) / std::max(1u, s.min.denominator);
      const double hi = static_cast<double>(s.max.numerator) / std::max(1u, s.max.denominator);
      const double step = static_cast<double>(s.step.numerator) / std::max(1u, s.step.denominator);
      double t = wanted > 0 ? std::clamp(1.0 / wanted, lo, hi) : lo;
      if (step > 0) t = std::min(hi, lo + std::round((t - lo) / step) * step);
      // Microsecond resolution keeps the fraction exact enough for any camera.
      chosen = v4l2_fract{static_cast<std::uint32_t>(std::llround(t * 1e6)), 1'000'000u};
    } else if (wanted > 0) {
      n->notes.push_back("the driver lists no frame intervals: VIDIOC_S_PARM asks " +
                         std::to_string(wanted) + " Hz as is");
      chosen = v4l2_fract{1000u, static_cast<std::uint32_t>(std::llround(wanted * 1000))};
    }
    if (!chosen) return;
    plan->interval = chosen;
    if (wanted > 0) {
      const double rate = RateHz(*chosen);
      if (std::abs(rate - wanted) > 1e-6 * wanted) {
        std::ostringstream note;
        note << "frame_rate_hz " << wanted << " -> " << rate << " (the driver's nearest interval "
             << chosen->numerator << "/" << chosen->denominator << " s)";
        Adjust(n, note.str());
        n->config.frame_rate_hz = rate;
      }
    }
  }

  void PlanControls(const CaptureConfig& req, Negotiation* n, Plan* plan) const {
    if (req.exposure_us) {
      if (!exposure_absolute.present) {
        Adjust(n, "exposure_us unset: the device has no V4L2_CID_EXPOSURE_ABSOLUTE");
        n->config.exposure_us.reset();
      } else {
        const std::int32_t units = Fit(exposure_absolute, std::llround(*req.exposure_us / 100.0));
        const double applied = units * 100.0;
        if (applied != *req.exposure_us) {
          std::ostringstream note;
          note << "exposure_us " << *req.exposure_us << " -> " << applied
               << " (V4L2_CID_EXPOSURE_ABSOLUTE counts 100 us, range " << exposure_absolute.minimum
               << ".." << exposure_absolute.maximum << " step " << exposure_absolute.step << ")";
          Adjust(n, note.str());
        }
        plan->exposure_units = units;
        n->config.exposure_us = applied;
      }
    }
    if (req.gain_db) {
      if (!gain.present) {
        Adjust(n, "gain_db unset: the device has no V4L2_CID_GAIN");
        n->config.gain_db.reset();
      } else {
        const std::int32_t raw = Fit(gain, std::llround(*req.gain_db));
        std::ostringstream note;
        note << "gain_db " << *req.gain_db << " is applied as the raw V4L2_CID_GAIN value " << raw
             << " (V4L2 defines no gain unit; range " << gain.minimum << ".." << gain.maximum
             << ")";
        Adjust(n, note.str());
        plan->gain_raw = raw;
        n->config.gain_db = raw;
      }
    }
  }

  Negotiation MakePlan(const CaptureConfig& req, Plan* plan) const {
    Negotiation n;
    n.config = req;
    if (req.trigger == TriggerMode::kSoftware) {
      Refuse(&n, "the v4l2 backend has no software trigger (free-run only)");
    }
    if (req.offset_x != 0 || req.offset_y != 0) {
      Refuse(&n, "the v4l2 backend has no region of interest: offset_x and offset_y must be 0");
    }
    if (!Decodes(V4L2_PIX_FMT_YUYV, req.pixel_format)) {
      Refuse(&n, "the v4l2 backend delivers Mono8 or RGB8, not " +
                     std::string(PixelFormatName(req.pixel_format)));
    }
    if (n.validity == ConfigValidity::kInvalid) return n;
    PlanFormat(req, &n, plan);
    if (n.validity == ConfigValidity::kInvalid) return n;
    PlanFrameRate(req, &n, plan);
    PlanControls(req, &n, plan);
    return n;
  }

  Status SetControl(std::uint32_t id, const char* name, std::int32_t value) {
    v4l2_control c{};
    c.id = id;
    c.value = value;
    const int e = dev->Ioctl(VIDIOC_S_CTRL, &c);
    if (e != 0)
      return IoctlStatus(VIDIOC_S_CTRL, e, std::string(name) + "=" + std::to_string(value));
    return Status::Ok();
  }

  Status Apply(const CaptureConfig& negotiated) {
    Plan plan;
    const Negotiation n = MakePlan(negotiated, &plan);
    if (n.validity == ConfigValidity::kInvalid) {
      return Status(ErrorCode::kIoError,
                    "the device no longer accepts the negotiated "
                    "configuration: " +
                        (n.notes.empty() ? "" : n.notes[0]));
    }
    applied = false;
    v4l2_format f{};
    f.type = kCaptureType;
    f.fmt.pix = plan.pix;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (const int e = dev->Ioctl(VIDIOC_S_FMT, &f); e != 0) {
      if (e == EBUSY) {
        return Status(ErrorCode::kIoError,
                      "VIDIOC_S_FMT: device busy (is another process streaming from it?)");
      }
      return IoctlStatus(VIDIOC_S_FMT, e, FourccName(plan.pix.pixelformat));
    }
    const v4l2_pix_format& got = f.fmt.pix;
    if (got.width != plan.pix.width || got.height != plan.pix.height ||
        got.pixelformat != plan.pix.pixelformat) {
      return Status(ErrorCode::kIoError,
                    "VIDIOC_S_FMT answered " + FourccName(got.pixelformat) + " " +
                        std::to_string(got.width) + "x" + std::to_string(got.height) +
                        " where VIDIOC_TRY_FMT promised " + FourccName(plan.pix.pixelformat) + " " +
                        std::to_string(plan.pix.width) + "x" + std::to_string(plan.pix.height));
    }
    pix = got;
    if (!IsJpeg(pix.pixelformat)) {
      const std::uint32_t min_line = pix.width * (pix.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1);
      pix.bytesperline = std::max(pix.bytesperline, min_line);
      pix.sizeimage = std::max(pix.sizeimage, pix.bytesperline * pix.height);
    }
    if (plan.interval) {
      v4l2_streamparm p{};
      p.type = kCaptureType;
      p.parm.capture.timeperframe = *plan.interval;
      if (const int e = dev->Ioctl(VIDIOC_S_PARM, &p); e != 0) {
        return IoctlStatus(VIDIOC_S_PARM, e);
      }
      const double want = RateHz(*plan.interval);
      const double got_rate = RateHz(p.parm.capture.timeperframe);
      if (std::abs(got_rate - want) > 0.005 * want) {
        return Status(ErrorCode::kIoError, "VIDIOC_S_PARM set " + std::to_string(got_rate) +
                                               " Hz where " + std::to_string(want) +
                                               " Hz was negotiated");
      }
    }
    if (plan.exposure_units) {
      if (exposure_auto.present) {
        if (Status s =
                SetControl(V4L2_CID_EXPOSURE_AUTO, "V4L2_CID_EXPOSURE_AUTO", V4L2_EXPOSURE_MANUAL);
            !s.ok()) {
          return s;
        }
      }
      if (Status s = SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, "V4L2_CID_EXPOSURE_ABSOLUTE",
                                *plan.exposure_units);
          !s.ok()) {
        return s;
      }
    }
    if (plan.gain_raw) {
      if (autogain.present) {
        if (Status s = SetControl(V4L2_CID_AUTOGAIN, "V4L2_CID_AUTOGAIN", 0); !s.ok()) return s;
      }
      if (Status s = SetControl(V4L2_CID_GAIN, "V4L2_CID_GAIN", *plan.gain_raw); !s.ok()) {
        return s;
      }
    }
    out = negotiated.pixel_format;
    range = pix.quantization == V4L2_QUANTIZATION_FULL_RANGE ? YuvRange::kFull : YuvRange::kLimited;
    exposure_us = n.config.exposure_us.value_or(0.0);
    gain_value = n.config.gain_db.value_or(0.0);
    applied = true;
    return Status::Ok();
  }

  // Unmaps every buffer and frees them in the driver (errors ignored: this is cleanup, and
  // after an unplug the driver answers ENODEV to everything).
  void ReleaseBuffers() {
    for (Buffer& b : buffers) {
      if (b.address != nullptr) dev->Munmap(b.address, b.length);
    }
    const bool had_buffers = !buffers.empty();
    buffers.clear();
    if (had_buffers) {
      v4l2_requestbuffers r{};
      r.type = kCaptureType;
      r.memory = V4L2_MEMORY_MMAP;
      r.count = 0;
      dev->Ioctl(VIDIOC_REQBUFS, &r);
    }
  }

  int Queue(std::uint32_t index) {
    v4l2_buffer b{};
    b.type = kCaptureType;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    return dev->Ioctl(VIDIOC_QBUF, &b);
  }

  Status Start(int buffer_count) {
    if (!applied) {
      return Status(ErrorCode::kWrongState,
                    "the last Configure failed after changing the device: Configure again");
    }
    v4l2_requestbuffers r{};
    r.type = kCaptureType;
    r.memory = V4L2_MEMORY_MMAP;
    r.count = static_cast<std::uint32_t>(buffer_count);
    if (const int e = dev->Ioctl(VIDIOC_REQBUFS, &r); e != 0) {
      if (e == EINVAL) {
        return Status(ErrorCode::kUnsupported, "VIDIOC_REQBUFS: the driver has no mmap streaming");
      }
      return IoctlStatus(VIDIOC_REQBUFS, e);
    }
    if (r.count < 2) {
      buffers.resize(r.count);
      ReleaseBuffers();
      return Status(ErrorCode::kIoError, "VIDIOC_REQBUFS granted " + std::to_string(r.count) +
                                             " buffers; streaming needs at least 2");
    }
    buffers.resize(r.count);
    for (std::uint32_t i = 0; i < r.count; ++i) {
      v4l2_buffer b{};
      b.type = kCaptureType;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      int e = dev->Ioctl(VIDIOC_QUERYBUF, &b);
      Status failed;
      if (e != 0) {
        failed = IoctlStatus(VIDIOC_QUERYBUF, e, "buffer " + std::to_string(i));
      } else if ((e = dev->Mmap(b.length, b.m.offset, &buffers[i].address)) != 0) {
        failed = Status(e == ENODEV ? ErrorCode::kDeviceLost : ErrorCode::kIoError,
                        "mmap of buffer " + std::to_string(i) + " failed: " + ErrnoText(e));
      } else {
        buffers[i].length = b.length;
      }
      if (!failed.ok()) {
        ReleaseBuffers();
        return failed;
      }
    }
    for (std::uint32_t i = 0; i < r.count; ++i) {
      if (const int e = Queue(i); e != 0) {
        ReleaseBuffers();
        return IoctlStatus(VIDIOC_QBUF, e, "buffer " + std::to_string(i));
      }
    }
    int type = kCaptureType;
    if (const int e = dev->Ioctl(VIDIOC_STREAMON, &type); e != 0) {
      ReleaseBuffers();
      return IoctlStatus(VIDIOC_STREAMON, e);
    }
    first_sequence.reset();
    deferred.reset();
    return Status::Ok();
  }

  Status Stop() {
    int type = kCaptureType;
    const int e = dev->Ioctl(VIDIOC_STREAMOFF, &type);
    ReleaseBuffers();
    deferred.reset();
    if (e != 0 && e != ENODEV) return IoctlStatus(VIDIOC_STREAMOFF, e);
    return Status::Ok();
  }

  // POLLERR / POLLHUP and no buffer: the device is gone, or the driver put the stream in its
  // error state (vb2 answers POLLERR after vb2_queue_error).
  Status StreamError(short revents) {
    v4l2_capability cap{};
    const int e = dev->Ioctl(VIDIOC_QUERYCAP, &cap);
    if (e == ENODEV || (revents & POLLNVAL)) {
      return Status(ErrorCode::kDeviceLost, options.path + " is gone (poll reported " +
                                                ((revents & POLLHUP) ? "POLLHUP" : "POLLERR") +
                                                ", VIDIOC_QUERYCAP: " + ErrnoText(e ? e : ENODEV) +
                                                ")");
    }
    return Status(ErrorCode::kIoError,
                  "poll reported POLLERR while " + options.path +
                      " is still present: the driver stopped the stream (Stop and Start again)");
  }

  // One dequeued buffer into a frame, or a failure (counted) when it must not be delivered.
  Result<Frame> Take(const v4l2_buffer& b) {
    if (!first_sequence) {
      first_sequence = b.sequence;
    } else {
      const std::uint32_t step = b.sequence - last_sequence;  // wraps like the driver's counter
      if (step > 1 && step < 0x80000000u) underruns += step - 1;
    }
    last_sequence = b.sequence;

    auto fail = [&](const std::string& why) -> Status {
      ++failures;
      return Status(ErrorCode::kIoError, why);
    };
    if (b.flags & V4L2_BUF_FLAG_ERROR) return fail("V4L2_BUF_FLAG_ERROR (corrupt frame)");
    const Buffer& buffer = buffers[b.index];
    const std::size_t used = std::min<std::size_t>(b.bytesused, buffer.length);
    const auto* data = static_cast<const std::uint8_t*>(buffer.address);
    const int width = static_cast<int>(pix.width), height = static_cast<int>(pix.height);
    Frame frame;
    if (IsJpeg(pix.pixelformat)) {
      if (used == 0) return fail("empty MJPEG frame");
      Result<Frame> decoded = DecodeMjpeg(data, used, width, height, out);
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
                  ? DecodeYuyv(data, pix.bytesperline, width, height, range, out)
                  : DecodeGrey(data, pix.bytesperline, width, height);
    }
    if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      frame.timestamp_ns = static_cast<std::int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                           static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000;
    } else {
      frame.timestamp_ns = MonotonicNowNs();
    }
    frame.sequence = b.sequence - *first_sequence;
    frame.device_id = uri;
    frame.complete = true;
    frame.exposure_us = exposure_us;
    frame.gain_db = gain_value;
    return frame;
  }

  Result<Frame> Wait(int timeout_ms) {
    if (deferred) {
      Status s = *deferred;
      deferred.reset();
      return s;
    }
    using Clock = std::chrono::steady_clock;
    const Clock::time_point deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
      short revents = 0;
      if (const int e =
              dev->Poll(static_cast<int>(std::max<std::int64_t>(0, left.count())), &revents);
          e != 0) {
        if (e == ENODEV) return Status(ErrorCode::kDeviceLost, "poll: " + ErrnoText(e));
        return Status(ErrorCode::kIoError, "poll failed: " + ErrnoText(e));
      }
      if (revents == 0) {
        if (Clock::now() < deadline) continue;
        return Status(ErrorCode::kTimeout, "no frame from " + options.path + " within " +
                                               std::to_string(timeout_ms) + " ms");
      }
      v4l2_buffer b{};
      b.type = kCaptureType;
      b.memory = V4L2_MEMORY_MMAP;
      const int e = dev->Ioctl(VIDIOC_DQBUF, &b);
      if (e == EAGAIN) {
        if (revents & (POLLERR | POLLHUP | POLLNVAL)) return StreamError(revents);
        continue;  // woken without a buffer: wait again
      }
      if (e == EIO) {
        ++failures;
        return Status(ErrorCode::kIoError,
                      "VIDIOC_DQBUF failed with EIO: a frame was lost to a device error");
      }
      if (e != 0) return IoctlStatus(VIDIOC_DQBUF, e);
      if (b.index >= buffers.size()) {
        return Status(ErrorCode::kIoError, "VIDIOC_DQBUF returned buffer " +
                                               std::to_string(b.index) + " of " +
                                               std::to_string(buffers.size()));
      }
      Result<Frame> frame = Take(b);
      if (const int q = Queue(b.index); q != 0) {
        Status s = IoctlStatus(VIDIOC_QBUF, q, "buffer " + std::to_string(b.index));
        if (!frame.ok()) return s;
        deferred = s;  // deliver the good frame now, the failure on the next call
        return frame;
      }
      if (frame.ok()) return frame;
      // A failed frame (counted in Take): keep waiting for a good one until the deadline.
    }
  }
};

V4l2Backend::V4l2Backend(std::string uri, V4l2Options options, V4l2Opener opener)
    : Backend(uri), impl_(std::make_unique<Impl>()) {
  impl_->uri = std::move(uri);
  impl_->options = std::move(options);
  impl_->opener = std::move(opener);
}

V4l2Backend::~V4l2Backend() { Close(); }

std::string V4l2Backend::model() const {
  if (impl_->card.empty()) return {};
  return impl_->card + " (" + impl_->driver + ")";
}

Status V4l2Backend::OpenDevice() {
  Impl& m = *impl_;
  Result<std::unique_ptr<V4l2Device>> dev = m.opener(m.options.path);
  if (!dev.ok()) return dev.status();
  std::unique_ptr<V4l2Device> d = std::move(dev.value());

  v4l2_capability cap{};
  if (const int e = d->Ioctl(VIDIOC_QUERYCAP, &cap); e != 0) {
    if (e == ENOTTY || e == EINVAL) {
      return Status(ErrorCode::kUnsupported, m.options.path + " is not a V4L2 device");
    }
    return IoctlStatus(VIDIOC_QUERYCAP, e);
  }
  if (std::string problem = CaptureProblem(cap); !problem.empty()) {
    return Status(ErrorCode::kUnsupported, m.options.path + " " + problem);
  }

  std::vector<std::uint32_t> formats;
  for (std::uint32_t i = 0; i < kMaxEnumerated; ++i) {
    v4l2_fmtdesc f{};
    f.index = i;
    f.type = kCaptureType;
    const int e = d->Ioctl(VIDIOC_ENUM_FMT, &f);
    if (e == EINVAL) break;  // the end of the list
    if (e != 0) return IoctlStatus(VIDIOC_ENUM_FMT, e);
    formats.push_back(f.pixelformat);
  }
  v4l2_format current{};
  current.type = kCaptureType;
  if (const int e = d->Ioctl(VIDIOC_G_FMT, &current); e != 0) {
    return IoctlStatus(VIDIOC_G_FMT, e);
  }
  v4l2_streamparm parm{};
  parm.type = kCaptureType;
  const bool timeperframe =
      d->Ioctl(VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);

  m.card = CString(cap.card, sizeof cap.card);
  m.driver = CString(cap.driver, sizeof cap.driver);
  m.formats = std::move(formats);
  m.current = current.fmt.pix;
  m.timeperframe = timeperframe;
  m.exposure_auto = QueryControl(*d, V4L2_CID_EXPOSURE_AUTO);
  m.exposure_absolute = QueryControl(*d, V4L2_CID_EXPOSURE_ABSOLUTE);
  m.gain = QueryControl(*d, V4L2_CID_GAIN);
  m.autogain = QueryControl(*d, V4L2_CID_AUTOGAIN);
  m.applied = false;
  m.dev = std::move(d);
  return Status::Ok();
}

Negotiation V4l2Backend::ValidateConfig(const CaptureConfig& requested) const {
  Impl::Plan plan;
  return impl_->MakePlan(requested, &plan);
}

Status V4l2Backend::ApplyConfig(const CaptureConfig& negotiated) {
  return impl_->Apply(negotiated);
}

Status V4l2Backend::StartDevice() { return impl_->Start(config().buffer_count); }

Status V4l2Backend::StopDevice() { return impl_->Stop(); }

void V4l2Backend::CloseDevice() {
  if (!impl_->dev) return;
  impl_->ReleaseBuffers();
  impl_->dev.reset();
  impl_->applied = false;
}

Result<Frame> V4l2Backend::WaitDeviceFrame(int timeout_ms) { return impl_->Wait(timeout_ms); }

StreamStats V4l2Backend::DeviceStats() const {
  StreamStats s;
  s.failures = impl_->failures;
  s.underruns = impl_->underruns;
  return s;
}

Result<V4l2Options> V4l2OptionsFromUri(const DeviceUri& uri) {
  V4l2Options options;
  if (uri.target.empty() || uri.target[0] != '/') {
    return Status(ErrorCode::kInvalidArgument,
                  "a v4l2 URI names the device node: v4l2:///dev/videoN, got '" + uri.text + "'");
  }
  options.path = uri.target;
  for (const auto& [key, value] : uri.params) {
    if (key != "fourcc") {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown v4l2 URI parameter '" + key + "' (known: fourcc)");
    }
    if (value.size() != 4) {
      return Status(ErrorCode::kInvalidArgument,
                    "fourcc must be four characters (GREY, YUYV, MJPG), got '" + value + "'");
    }
    options.fourcc = v4l2_fourcc(value[0], value[1], value[2], value[3]);
  }
  return options;
}

Result<std::unique_ptr<Backend>> CreateV4l2Backend(const DeviceUri& uri) {
  Result<V4l2Options> options = V4l2OptionsFromUri(uri);
  if (!options.ok()) return options.status();
  return std::unique_ptr<Backend>(
      new V4l2Backend(uri.text, std::move(options.value()), OpenSystemV4l2Device));
}

std::vector<std::string> V4l2DeviceNodes() {
  std::vector<std::pair<long, std::string>> nodes;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= 5 || name.compare(0, 5, "video") != 0) continue;
    const std::string digits = name.substr(5);
    if (digits.size() > 9 ||
        !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    nodes.emplace_back(std::stol(digits), entry.path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  std::vector<std::string> paths;
  for (auto& [number, path] : nodes) paths.push_back(std::move(path));
  return paths;
}

std::vector<DeviceInfo> ListV4l2Devices(const std::vector<std::string>& paths,
                                        const V4l2Opener& opener) {
  std::vector<DeviceInfo> devices;
  for (const std::string& path : paths) {
    Result<std::unique_ptr<V4l2Device>> dev = opener(path);
    if (!dev.ok()) continue;
    v4l2_capability cap{};
    if (dev.value()->Ioctl(VIDIOC_QUERYCAP, &cap) != 0) continue;
    if (!CaptureProblem(cap).empty()) continue;
    devices.push_back(
        {"v4l2://" + path, "v4l2",
         CString(cap.card, sizeof cap.card) + " (" + CString(cap.driver, sizeof cap.driver) + ")"});
  }
  return devices;
}

std::vector<DeviceInfo> ListV4l2Devices() {
  return ListV4l2Devices(V4l2DeviceNodes(), OpenSystemV4l2Device);
}

}  // namespace omnipolar::capture
