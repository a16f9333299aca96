#include "capture/v4l2/v4l2_negotiation.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>

namespace omnipolar::capture {
namespace {

constexpr std::uint32_t kCaptureType = V4L2_BUF_TYPE_VIDEO_CAPTURE;
// Bounds on driver answers the backend loops over, so that a broken driver cannot hang it.
constexpr std::uint32_t kMaxEnumerated = 256;

// Whether the backend can turn device format `fourcc` into `out`.
bool Decodes(std::uint32_t fourcc, PixelFormat out) {
  if (out != PixelFormat::kMono8 && out != PixelFormat::kRGB8) return false;
  if (fourcc == V4L2_PIX_FMT_GREY) return out == PixelFormat::kMono8;
  return fourcc == V4L2_PIX_FMT_YUYV || IsV4l2Jpeg(fourcc);
}

std::vector<std::uint32_t> Preference(PixelFormat out) {
  if (out == PixelFormat::kMono8) {
    return {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG};
  }
  return {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_JPEG};
}

std::string ErrnoText(int error) { return std::strerror(error); }

V4l2Control QueryControl(V4l2Device& dev, std::uint32_t id) {
  v4l2_queryctrl q{};
  q.id = id;
  V4l2Control c;
  if (dev.Ioctl(VIDIOC_QUERYCTRL, &q) != 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED)) return c;
  c.present = true;
  c.minimum = q.minimum;
  c.maximum = q.maximum;
  c.step = std::max<std::int32_t>(q.step, 1);
  return c;
}

// Clamps and steps `value` into the control's range.
std::int32_t Fit(const V4l2Control& c, long long value) {
  long long v = std::clamp<long long>(value, c.minimum, c.maximum);
  v = c.minimum + (v - c.minimum + c.step / 2) / c.step * c.step;
  if (v > c.maximum) v -= c.step;
  return static_cast<std::int32_t>(v);
}

double RateHz(const v4l2_fract& interval) {
  return interval.numerator == 0 ? 0.0
                                 : static_cast<double>(interval.denominator) / interval.numerator;
}

Status SetControl(V4l2Device& dev, std::uint32_t id, const char* name, std::int32_t value) {
  v4l2_control c{};
  c.id = id;
  c.value = value;
  const int e = dev.Ioctl(VIDIOC_S_CTRL, &c);
  if (e != 0)
    return V4l2IoctlStatus(VIDIOC_S_CTRL, e, std::string(name) + "=" + std::to_string(value));
  return Status::Ok();
}

}  // namespace

bool IsV4l2Jpeg(std::uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG;
}

Status V4l2IoctlStatus(unsigned long request, int error, const std::string& detail) {
  std::string message = V4l2IoctlName(request) + (detail.empty() ? "" : " " + detail) +
                        " failed: " + ErrnoText(error);
  if (error == ENODEV) return Status(ErrorCode::kDeviceLost, message + " (device unplugged?)");
  return Status(ErrorCode::kIoError, message);
}

Result<V4l2Modes> V4l2Modes::Read(V4l2Device& dev, std::uint32_t fourcc_forced) {
  V4l2Modes m;
  m.fourcc_forced = fourcc_forced;
  for (std::uint32_t i = 0; i < kMaxEnumerated; ++i) {
    v4l2_fmtdesc f{};
    f.index = i;
    f.type = kCaptureType;
    const int e = dev.Ioctl(VIDIOC_ENUM_FMT, &f);
    if (e == EINVAL) break;  // the end of the list
    if (e != 0) return V4l2IoctlStatus(VIDIOC_ENUM_FMT, e);
    m.formats.push_back(f.pixelformat);
  }
  v4l2_format current{};
  current.type = kCaptureType;
  if (const int e = dev.Ioctl(VIDIOC_G_FMT, &current); e != 0) {
    return V4l2IoctlStatus(VIDIOC_G_FMT, e);
  }
  v4l2_streamparm parm{};
  parm.type = kCaptureType;
  m.timeperframe = dev.Ioctl(VIDIOC_G_PARM, &parm) == 0 &&
                   (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
  m.current = current.fmt.pix;
  m.exposure_auto = QueryControl(dev, V4L2_CID_EXPOSURE_AUTO);
  m.exposure_absolute = QueryControl(dev, V4L2_CID_EXPOSURE_ABSOLUTE);
  m.gain = QueryControl(dev, V4L2_CID_GAIN);
  m.autogain = QueryControl(dev, V4L2_CID_AUTOGAIN);
  return m;
}

std::string V4l2Modes::FormatList() const {
  std::string list;
  for (std::uint32_t f : formats) list += (list.empty() ? "" : ", ") + FourccName(f);
  return list.empty() ? "none" : list;
}

bool V4l2Modes::Enumerates(std::uint32_t fourcc) const {
  return std::find(formats.begin(), formats.end(), fourcc) != formats.end();
}

V4l2Modes::Intervals V4l2Modes::ListIntervals(V4l2Device& dev, const v4l2_pix_format& p) const {
  Intervals out;
  for (std::uint32_t i = 0; i < kMaxEnumerated; ++i) {
    v4l2_frmivalenum e{};
    e.index = i;
    e.pixel_format = p.pixelformat;
    e.width = p.width;
    e.height = p.height;
    if (dev.Ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &e) != 0) break;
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

// Tries the format: fills *answer with the driver's answer. Returns 0 or the errno.
int V4l2Modes::TryFormat(V4l2Device& dev, std::uint32_t fourcc, int width, int height,
                         v4l2_pix_format* answer) const {
  v4l2_format f{};
  f.type = kCaptureType;
  f.fmt.pix.width = static_cast<std::uint32_t>(width);
  f.fmt.pix.height = static_cast<std::uint32_t>(height);
  f.fmt.pix.pixelformat = fourcc;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  const int e = dev.Ioctl(VIDIOC_TRY_FMT, &f);
  if (e == ENOTTY) {
    // VIDIOC_TRY_FMT is optional for old drivers: take the request as the prediction;
    // ApplyConfig's S_FMT answer is then checked against it.
    *answer = f.fmt.pix;
    return 0;
  }
  if (e == 0) *answer = f.fmt.pix;
  return e;
}

void V4l2Modes::PlanFormat(V4l2Device& dev, const CaptureConfig& req, Negotiation* n,
                           V4l2Plan* plan) const {
  std::vector<std::uint32_t> candidates;
  if (fourcc_forced != 0) {
    if (!Decodes(fourcc_forced, req.pixel_format)) {
      Refuse(n, "device format " + FourccName(fourcc_forced) +
                    " (fourcc= in the URI) cannot "
                    "give " +
                    std::string(PixelFormatName(req.pixel_format)));
      return;
    }
    candidates.push_back(fourcc_forced);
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
    const int e = TryFormat(dev, fourcc, width, height, &answer);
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

void V4l2Modes::PlanFrameRate(V4l2Device& dev, const CaptureConfig& req, Negotiation* n,
                              V4l2Plan* plan) const {
  const double wanted = req.frame_rate_hz;
  if (!timeperframe) {
    if (wanted > 0) {
      Adjust(n, "frame_rate_hz " + std::to_string(wanted) +
                    " -> 0: the device has no frame rate control (no V4L2_CAP_TIMEPERFRAME)");
      n->config.frame_rate_hz = 0.0;
    }
    return;
  }
  const Intervals listed = ListIntervals(dev, plan->pix);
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

void V4l2Modes::PlanControls(const CaptureConfig& req, Negotiation* n, V4l2Plan* plan) const {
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
           << " (V4L2 defines no gain unit; range " << gain.minimum << ".." << gain.maximum << ")";
      Adjust(n, note.str());
      plan->gain_raw = raw;
      n->config.gain_db = raw;
    }
  }
}

Negotiation V4l2Modes::Plan(V4l2Device& dev, const CaptureConfig& req, V4l2Plan* plan) const {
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
  PlanFormat(dev, req, &n, plan);
  if (n.validity == ConfigValidity::kInvalid) return n;
  PlanFrameRate(dev, req, &n, plan);
  PlanControls(req, &n, plan);
  return n;
}

Result<V4l2Format> V4l2Modes::Apply(V4l2Device& dev, const V4l2Plan& plan,
                                    const CaptureConfig& negotiated) const {
  V4l2Format format;
  v4l2_format f{};
  f.type = kCaptureType;
  f.fmt.pix = plan.pix;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  if (const int e = dev.Ioctl(VIDIOC_S_FMT, &f); e != 0) {
    if (e == EBUSY) {
      return Status(ErrorCode::kIoError,
                    "VIDIOC_S_FMT: device busy (is another process streaming from it?)");
    }
    return V4l2IoctlStatus(VIDIOC_S_FMT, e, FourccName(plan.pix.pixelformat));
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
  v4l2_pix_format& pix = format.pix;
  pix = got;
  if (!IsV4l2Jpeg(pix.pixelformat)) {
    const std::uint32_t min_line = pix.width * (pix.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1);
    pix.bytesperline = std::max(pix.bytesperline, min_line);
    pix.sizeimage = std::max(pix.sizeimage, pix.bytesperline * pix.height);
  }
  if (plan.interval) {
    v4l2_streamparm p{};
    p.type = kCaptureType;
    p.parm.capture.timeperframe = *plan.interval;
    if (const int e = dev.Ioctl(VIDIOC_S_PARM, &p); e != 0) {
      return V4l2IoctlStatus(VIDIOC_S_PARM, e);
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
      if (Status s = SetControl(dev, V4L2_CID_EXPOSURE_AUTO, "V4L2_CID_EXPOSURE_AUTO",
                                V4L2_EXPOSURE_MANUAL);
          !s.ok()) {
        return s;
      }
    }
    if (Status s = SetControl(dev, V4L2_CID_EXPOSURE_ABSOLUTE, "V4L2_CID_EXPOSURE_ABSOLUTE",
                              *plan.exposure_units);
        !s.ok()) {
      return s;
    }
  }
  if (plan.gain_raw) {
    if (autogain.present) {
      if (Status s = SetControl(dev, V4L2_CID_AUTOGAIN, "V4L2_CID_AUTOGAIN", 0); !s.ok()) return s;
    }
    if (Status s = SetControl(dev, V4L2_CID_GAIN, "V4L2_CID_GAIN", *plan.gain_raw); !s.ok()) {
      return s;
    }
  }
  format.out = negotiated.pixel_format;
  format.range =
      pix.quantization == V4L2_QUANTIZATION_FULL_RANGE ? YuvRange::kFull : YuvRange::kLimited;
  format.exposure_us = negotiated.exposure_us.value_or(0.0);
  format.gain_db = negotiated.gain_db.value_or(0.0);
  return format;
}

}  // namespace omnipolar::capture
