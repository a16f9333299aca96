#include "capture/config.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace omnipolar::capture {
void Adjust(Negotiation* n, std::string note) {
  if (n->validity == ConfigValidity::kValid) n->validity = ConfigValidity::kAdjusted;
  n->notes.push_back(std::move(note));
}

void Refuse(Negotiation* n, std::string reason) {
  n->validity = ConfigValidity::kInvalid;
  n->notes.push_back(std::move(reason));
}

const char* ConfigValidityName(ConfigValidity validity) {
  switch (validity) {
    case ConfigValidity::kValid:
      return "valid";
    case ConfigValidity::kAdjusted:
      return "adjusted";
    case ConfigValidity::kInvalid:
      break;
  }
  return "invalid";
}

const char* TriggerModeName(TriggerMode mode) {
  return mode == TriggerMode::kSoftware ? "software" : "free-run";
}

Negotiation CheckCommonLimits(const CaptureConfig& requested) {
  Negotiation n;
  n.config = requested;
  const CaptureConfig& c = requested;
  if (c.width < 0 || c.height < 0) Refuse(&n, "width and height must be >= 0 (0: default)");
  if (c.offset_x < 0 || c.offset_y < 0) Refuse(&n, "offset_x and offset_y must be >= 0");
  if (!(c.frame_rate_hz >= 0.0) || !std::isfinite(c.frame_rate_hz)) {
    Refuse(&n, "frame_rate_hz must be finite and >= 0 (0: as fast as the device goes)");
  }
  if (c.exposure_us && !(*c.exposure_us > 0.0 && std::isfinite(*c.exposure_us))) {
    Refuse(&n, "exposure_us must be finite and > 0");
  }
  if (c.gain_db && !std::isfinite(*c.gain_db)) Refuse(&n, "gain_db must be finite");
  if (c.buffer_count < 2 || c.buffer_count > 256) {
    Refuse(&n, "buffer_count must be in [2, 256]");
  }
  return n;
}

int AdjustInt(const char* name, int value, int lo, int hi, int step, Negotiation* negotiation) {
  int adjusted = std::clamp(value, lo, hi);
  if (step > 1) adjusted = lo + (adjusted - lo) / step * step;
  if (adjusted != value) {
    std::ostringstream out;
    out << name << " " << value << " -> " << adjusted << " (range " << lo << ".." << hi << ", step "
        << step << ")";
    Adjust(negotiation, out.str());
  }
  return adjusted;
}

double AdjustDouble(const char* name, double value, double lo, double hi,
                    Negotiation* negotiation) {
  const double adjusted = std::clamp(value, lo, hi);
  if (adjusted != value) {
    std::ostringstream out;
    out << name << " " << value << " -> " << adjusted << " (range " << lo << ".." << hi << ")";
    Adjust(negotiation, out.str());
  }
  return adjusted;
}

}  // namespace omnipolar::capture
