#include "capture/backend.h"

#include <string>

namespace omnipolar::capture {

const char* DeviceStateName(DeviceState state) {
  switch (state) {
    case DeviceState::kClosed:
      return "closed";
    case DeviceState::kOpen:
      return "open";
    case DeviceState::kConfigured:
      return "configured";
    case DeviceState::kStreaming:
      break;
  }
  return "streaming";
}

Status Backend::Require(DeviceState wanted, const char* call) const {
  if (state_ == wanted) return Status::Ok();
  return Status(ErrorCode::kWrongState, std::string(call) + " needs the device " +
                                            DeviceStateName(wanted) + ", it is " +
                                            DeviceStateName(state_));
}

Status Backend::Open() {
  if (Status s = Require(DeviceState::kClosed, "Open"); !s.ok()) return s;
  Status s = OpenDevice();
  if (s.ok()) state_ = DeviceState::kOpen;
  return s;
}

Status Backend::RequireConfigurable(const char* call) const {
  if (state_ == DeviceState::kOpen || state_ == DeviceState::kConfigured) return Status::Ok();
  return Status(
      ErrorCode::kWrongState,
      std::string(call) + " needs the device open or configured, it is " + DeviceStateName(state_));
}

Negotiation Backend::Negotiate(const CaptureConfig& requested) const {
  Negotiation common = CheckCommonLimits(requested);
  if (common.validity == ConfigValidity::kInvalid) return common;
  return ValidateConfig(requested);
}

Result<Negotiation> Backend::Validate(const CaptureConfig& requested) const {
  if (Status s = RequireConfigurable("Validate"); !s.ok()) return s;
  return Negotiate(requested);
}

Result<Negotiation> Backend::Configure(const CaptureConfig& requested) {
  if (Status s = RequireConfigurable("Configure"); !s.ok()) return s;
  Negotiation negotiation = Negotiate(requested);
  if (negotiation.validity == ConfigValidity::kInvalid) {
    std::string reasons;
    for (const std::string& note : negotiation.notes) {
      reasons += (reasons.empty() ? "" : "; ") + note;
    }
    return Status(ErrorCode::kInvalidArgument, "invalid configuration: " + reasons);
  }
  if (Status s = ApplyConfig(negotiation.config); !s.ok()) return s;
  config_ = negotiation.config;
  state_ = DeviceState::kConfigured;
  return negotiation;
}

Status Backend::Start() {
  if (Status s = Require(DeviceState::kConfigured, "Start"); !s.ok()) return s;
  Status s = StartDevice();
  if (s.ok()) state_ = DeviceState::kStreaming;
  return s;
}

Status Backend::Stop() {
  if (Status s = Require(DeviceState::kStreaming, "Stop"); !s.ok()) return s;
  Status s = StopDevice();
  // A device that fails to stop is no longer trusted to stream: it stays configured either way.
  state_ = DeviceState::kConfigured;
  return s;
}

Status Backend::Close() {
  if (state_ == DeviceState::kClosed) return Status::Ok();
  Status stopped = Status::Ok();
  if (state_ == DeviceState::kStreaming) stopped = StopDevice();
  CloseDevice();
  state_ = DeviceState::kClosed;
  return stopped;
}

Result<Frame> Backend::WaitFrame(int timeout_ms) {
  if (Status s = Require(DeviceState::kStreaming, "WaitFrame"); !s.ok()) return s;
  if (timeout_ms < 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "timeout_ms must be >= 0, got " + std::to_string(timeout_ms));
  }
  Result<Frame> frame = WaitDeviceFrame(timeout_ms);
  if (frame.ok()) {
    ++reader_stats_.completed;
  } else if (frame.status().code() == ErrorCode::kTimeout) {
    ++reader_stats_.timeouts;
  } else if (frame.status().code() == ErrorCode::kDeviceLost) {
    // The device is gone: release it so that Open() can start afresh when it is back.
    StopDevice();
    CloseDevice();
    state_ = DeviceState::kClosed;
  }
  return frame;
}

Status Backend::Trigger() {
  if (Status s = Require(DeviceState::kStreaming, "Trigger"); !s.ok()) return s;
  if (config_.trigger != TriggerMode::kSoftware) {
    return Status(ErrorCode::kWrongState, "Trigger needs trigger mode software, it is free-run");
  }
  return SendTrigger();
}

Status Backend::SendTrigger() {
  return Status(ErrorCode::kUnsupported, backend_name() + " has no software trigger");
}

StreamStats Backend::stats() const {
  StreamStats s = DeviceStats();
  s.completed = reader_stats_.completed;
  s.timeouts = reader_stats_.timeouts;
  return s;
}

}  // namespace omnipolar::capture
