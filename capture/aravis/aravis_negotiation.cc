#include "capture/aravis/aravis_negotiation.h"

#include <algorithm>
#include <sstream>

namespace omnipolar::capture {
namespace {

void MarkInvalid(Negotiation* n, const std::string& reason) {
  n->validity = ConfigValidity::kInvalid;
  n->notes.push_back(reason);
}

void MarkAdjusted(Negotiation* n, const std::string& note) {
  if (n->validity == ConfigValidity::kValid) n->validity = ConfigValidity::kAdjusted;
  n->notes.push_back(note);
}

std::string FormatList(const std::vector<PixelFormat>& formats) {
  std::string out;
  for (PixelFormat f : formats) out += (out.empty() ? "" : ", ") + std::string(PixelFormatName(f));
  return out.empty() ? "none of Mono8, Mono16, RGB8, BayerRG8" : out;
}

std::string NameList(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

// A size: 0 -> current; clamp and round down to the increment.
int NegotiateSize(const char* name, int requested, int current, const IntRange& range,
                  Negotiation* n) {
  const int value = requested == 0 ? current : requested;
  return AdjustInt(name, value, range.min, std::max(range.min, range.max),
                   std::max(1, range.increment), n);
}

}  // namespace

Negotiation NegotiateAravisConfig(const AravisLimits& limits, const CaptureConfig& requested) {
  Negotiation n;
  n.config = requested;
  CaptureConfig& c = n.config;

  // Region: sizes first, then offsets within what the sensor has left.
  IntRange width = limits.width;
  IntRange height = limits.height;
  if (limits.sensor_width > 0) width.max = std::min(width.max, limits.sensor_width);
  if (limits.sensor_height > 0) height.max = std::min(height.max, limits.sensor_height);
  c.width = NegotiateSize("width", requested.width, limits.current_width, width, &n);
  c.height = NegotiateSize("height", requested.height, limits.current_height, height, &n);
  const int sensor_w = limits.sensor_width > 0 ? limits.sensor_width : width.max;
  const int sensor_h = limits.sensor_height > 0 ? limits.sensor_height : height.max;
  c.offset_x = AdjustInt("offset_x", requested.offset_x, limits.offset_x.min,
                         std::max(limits.offset_x.min, sensor_w - c.width),
                         std::max(1, limits.offset_x.increment), &n);
  c.offset_y = AdjustInt("offset_y", requested.offset_y, limits.offset_y.min,
                         std::max(limits.offset_y.min, sensor_h - c.height),
                         std::max(1, limits.offset_y.increment), &n);

  if (std::find(limits.formats.begin(), limits.formats.end(), requested.pixel_format) ==
      limits.formats.end()) {
    std::string reason = "pixel format " + std::string(PixelFormatName(requested.pixel_format)) +
                         " is not offered by this camera; it offers " + FormatList(limits.formats);
    if (!limits.other_format_names.empty()) {
      reason +=
          " (and " + NameList(limits.other_format_names) + ", which omnipolar does not deliver)";
    }
    MarkInvalid(&n, reason);
  }

  if (requested.frame_rate_hz > 0.0) {
    if (limits.frame_rate_hz) {
      c.frame_rate_hz = AdjustDouble("frame_rate_hz", requested.frame_rate_hz,
                                     limits.frame_rate_hz->min, limits.frame_rate_hz->max, &n);
    } else {
      std::ostringstream note;
      note << "frame_rate_hz " << requested.frame_rate_hz
           << " -> 0: the camera has no frame-rate control, it runs at its own pace";
      MarkAdjusted(&n, note.str());
      c.frame_rate_hz = 0.0;
    }
  }

  if (requested.exposure_us) {
    if (limits.exposure_us) {
      c.exposure_us = AdjustDouble("exposure_us", *requested.exposure_us, limits.exposure_us->min,
                                   limits.exposure_us->max, &n);
    } else {
      MarkInvalid(&n, "exposure_us: the camera has no exposure-time control");
    }
  }
  if (requested.gain_db) {
    if (limits.gain_db) {
      c.gain_db =
          AdjustDouble("gain_db", *requested.gain_db, limits.gain_db->min, limits.gain_db->max, &n);
    } else {
      MarkInvalid(&n, "gain_db: the camera has no gain control");
    }
  }

  if (requested.trigger == TriggerMode::kSoftware && !limits.software_trigger) {
    MarkInvalid(&n, "trigger software: the camera has no software trigger source");
  }
  return n;
}

}  // namespace omnipolar::capture
