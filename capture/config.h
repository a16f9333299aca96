// Capture configuration and its negotiation: a backend answers a request with what it will
// actually do, and says whether that is what was asked (valid), close to it (adjusted: e.g. a
// frame rate rounded to what the sensor allows) or impossible (invalid).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "capture/frame.h"

namespace omnipolar::capture {

enum class TriggerMode { kFreeRun, kSoftware };

struct CaptureConfig {
  int width = 0;  // pixels; 0 = the device's default
  int height = 0;
  int offset_x = 0;  // region of interest, pixels from the sensor's top-left
  int offset_y = 0;
  PixelFormat pixel_format = PixelFormat::kMono8;
  double frame_rate_hz = 0.0;         // 0 = as fast as the device goes
  std::optional<double> exposure_us;  // unset = the device's automatic or current exposure
  std::optional<double> gain_db;
  TriggerMode trigger = TriggerMode::kFreeRun;
  int buffer_count = 8;  // frames queued between the device and the reader
};

enum class ConfigValidity { kValid, kAdjusted, kInvalid };

struct Negotiation {
  ConfigValidity validity = ConfigValidity::kValid;
  CaptureConfig config;            // what the backend will do (for kInvalid: unspecified)
  std::vector<std::string> notes;  // one line per adjustment or reason
};

const char* ConfigValidityName(ConfigValidity validity);
const char* TriggerModeName(TriggerMode mode);

// Checks what every backend requires (positive sizes, buffer count, finite rates); backends
// add their own limits on top. Returns kInvalid with the reasons, or kValid.
Negotiation CheckCommonLimits(const CaptureConfig& requested);

// Helpers for backends: record an adjustment (valid becomes adjusted) or a reason the request
// cannot be met (invalid), as one line of the notes.
void Adjust(Negotiation* negotiation, std::string note);
void Refuse(Negotiation* negotiation, std::string reason);

// Clamp a value into [lo, hi] (to a multiple of `step` from lo), noting
// the change in `negotiation` and marking it adjusted.
int AdjustInt(const char* name, int value, int lo, int hi, int step, Negotiation* negotiation);
double AdjustDouble(const char* name, double value, double lo, double hi, Negotiation* negotiation);

}  // namespace omnipolar::capture
