// What an Aravis camera can do (read from its GenICam features when it is opened or validated)
// and the negotiation of a CaptureConfig against it. Pure: no device access, so every rule is
// tested without a camera.
//
// Rules (each change is a note in the Negotiation and marks it adjusted):
// - width / height: 0 means the camera's current value; clamped into [min, max] and rounded down
//   to the increment. The region must fit the sensor: offset_x + width <= sensor_width, so the
//   offset is clamped into [0, sensor_width - width] and rounded down to its increment.
// - pixel format: one the camera offers, else invalid with the list of those it offers that
//   omnipolar delivers (and the camera's others, named, for the record).
// - frame_rate_hz: 0 = as fast as the camera goes; otherwise clamped into the camera's bounds.
//   A camera without a frame-rate control accepts only 0 (free-run at its own pace): adjusted.
// - exposure_us, gain_db: clamped into the bounds; a camera without the control: invalid.
// - trigger: software needs TriggerSource=Software on the camera, else invalid.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "capture/config.h"

namespace omnipolar::capture {

struct IntRange {
  int min = 0;
  int max = 0;
  int increment = 1;
};

struct DoubleRange {
  double min = 0.0;
  double max = 0.0;
};

struct AravisLimits {
  int sensor_width = 0;  // pixels; the region must fit inside
  int sensor_height = 0;
  IntRange width, height, offset_x, offset_y;
  int current_width = 0;  // what 0 (the default) resolves to
  int current_height = 0;
  std::vector<PixelFormat> formats;             // offered, in the camera's order, ours only
  std::vector<std::string> other_format_names;  // offered by the camera, not delivered by us
  std::optional<DoubleRange> frame_rate_hz;     // unset: no frame-rate control
  std::optional<DoubleRange> exposure_us;
  std::optional<DoubleRange> gain_db;
  bool software_trigger = false;
};

Negotiation NegotiateAravisConfig(const AravisLimits& limits, const CaptureConfig& requested);

}  // namespace omnipolar::capture
