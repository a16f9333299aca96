// The negotiation of the v4l2 backend (the rules are in v4l2_backend.h): what a capture node
// offers, read once at Open (its formats, current format, frame-interval control, exposure and
// gain controls); the plan a CaptureConfig turns into, asked of the driver with VIDIOC_TRY_FMT
// and VIDIOC_ENUM_FRAMEINTERVALS, so that planning changes nothing on the device; and setting a
// plan (VIDIOC_S_FMT, VIDIOC_S_PARM, VIDIOC_S_CTRL), checked against the driver's answers.
//
// Threading: one thread at a time, like the V4l2Device it is given.
#pragma once

#include <linux/videodev2.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "capture/config.h"
#include "capture/status.h"
#include "capture/v4l2/v4l2_decode.h"
#include "capture/v4l2/v4l2_device.h"

namespace omnipolar::capture {

// A V4L2 control's range (VIDIOC_QUERYCTRL); absent when the driver has none or disables it.
struct V4l2Control {
  bool present = false;
  std::int32_t minimum = 0, maximum = 0, step = 1;
};

// What a configuration turns into on the device.
struct V4l2Plan {
  v4l2_pix_format pix{};               // the driver's TRY_FMT answer
  std::optional<v4l2_fract> interval;  // for VIDIOC_S_PARM
  std::optional<std::int32_t> exposure_units;
  std::optional<std::int32_t> gain_raw;
};

// What the device streams once a plan is set: the frames' layout and metadata.
struct V4l2Format {
  v4l2_pix_format pix{};  // bytesperline and sizeimage at least what the format needs
  PixelFormat out = PixelFormat::kMono8;
  YuvRange range = YuvRange::kLimited;
  double exposure_us = 0.0, gain_db = 0.0;
};

// What a capture node offers, and the negotiation against it.
struct V4l2Modes {
  std::uint32_t fourcc_forced = 0;  // the URI's fourcc=, 0 = choose (v4l2_backend.h)
  std::vector<std::uint32_t> formats;
  v4l2_pix_format current{};
  bool timeperframe = false;
  V4l2Control exposure_auto, exposure_absolute, gain, autogain;

  // Reads them from a node that VIDIOC_QUERYCAP showed to be a streaming capture device;
  // an ioctl failure as its Status (kDeviceLost for ENODEV).
  static Result<V4l2Modes> Read(V4l2Device& dev, std::uint32_t fourcc_forced);

  // The negotiation of `requested`; `plan` receives what to set. Only asks the driver.
  Negotiation Plan(V4l2Device& dev, const CaptureConfig& requested, V4l2Plan* plan) const;
  // Sets a plan that Plan made of `negotiated` (its output config). kIoError when the driver
  // answers other than its TRY_FMT promised; kDeviceLost for ENODEV. A failure may leave the
  // device changed in part: the backend then refuses to Start until a Configure succeeds.
  Result<V4l2Format> Apply(V4l2Device& dev, const V4l2Plan& plan,
                           const CaptureConfig& negotiated) const;

 private:
  // The frame intervals the driver lists for a format and size: discrete values, or a
  // [min, max] range with a step (stepwise / continuous). Empty when it lists none.
  struct Intervals {
    std::vector<v4l2_fract> discrete;
    std::optional<v4l2_frmival_stepwise> stepwise;
  };
  std::string FormatList() const;
  bool Enumerates(std::uint32_t fourcc) const;
  Intervals ListIntervals(V4l2Device& dev, const v4l2_pix_format& p) const;
  int TryFormat(V4l2Device& dev, std::uint32_t fourcc, int width, int height,
                v4l2_pix_format* answer) const;
  void PlanFormat(V4l2Device& dev, const CaptureConfig& req, Negotiation* n, V4l2Plan* plan) const;
  void PlanFrameRate(V4l2Device& dev, const CaptureConfig& req, Negotiation* n,
                     V4l2Plan* plan) const;
  void PlanControls(const CaptureConfig& req, Negotiation* n, V4l2Plan* plan) const;
};

// Whether a device format is JPEG-coded (MJPG, JPEG).
bool IsV4l2Jpeg(std::uint32_t fourcc);
// An ioctl failure as a Status: ENODEV means the device went away (kDeviceLost).
Status V4l2IoctlStatus(unsigned long request, int error, const std::string& detail = "");

}  // namespace omnipolar::capture
