// One interface for every capture backend. The public, non-virtual methods own the state
// machine (closed -> open -> configured -> streaming) and call the protected virtuals that a
// backend fills in; a call in the wrong state returns kWrongState and changes nothing.
//
// Threading: a Backend has one owner thread. WaitFrame blocks that thread up to its timeout;
// backends that capture on a thread of their own hand frames over through a FrameQueue.
// When a device goes away, WaitFrame returns kDeviceLost and the backend is closed: Open() again
// once the device is back.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>

#include "capture/config.h"
#include "capture/frame.h"
#include "capture/status.h"

namespace omnipolar::capture {

enum class DeviceState { kClosed, kOpen, kConfigured, kStreaming };
const char* DeviceStateName(DeviceState state);

struct StreamStats {
  std::uint64_t completed = 0;        // good frames delivered
  std::uint64_t failures = 0;         // frames that arrived incomplete or corrupt (not delivered)
  std::uint64_t underruns = 0;        // frames the device produced with no free buffer
  std::uint64_t dropped = 0;          // frames dropped because the reader fell behind
  std::uint64_t missing_packets = 0;  // network backends: packets never received
  std::uint64_t resent_packets = 0;
  std::uint64_t timeouts = 0;  // WaitFrame calls that saw no frame in time
};

class Backend {
 public:
  virtual ~Backend() = default;
  Backend(const Backend&) = delete;
  Backend& operator=(const Backend&) = delete;

  DeviceState state() const { return state_; }
  const std::string& uri() const { return uri_; }
  // The backend's scheme name ("sim", "aravis", ...) and the device's model, once open.
  virtual std::string backend_name() const = 0;
  virtual std::string model() const { return {}; }

  Status Open();  // closed -> open
  // What Configure would do with this request, without doing it (open or configured).
  Result<Negotiation> Validate(const CaptureConfig& requested) const;
  // open | configured -> configured; an invalid request fails with the reasons and changes
  // nothing. The negotiated configuration is kept in config().
  Result<Negotiation> Configure(const CaptureConfig& requested);
  Status Start();                           // configured -> streaming
  Status Stop();                            // streaming -> configured
  Status Close();                           // any -> closed; stops first
  Result<Frame> WaitFrame(int timeout_ms);  // streaming
  Status Trigger();                         // streaming, software trigger
  const CaptureConfig& config() const { return config_; }
  StreamStats stats() const;

 protected:
  explicit Backend(std::string uri) : uri_(std::move(uri)) {}

  virtual Status OpenDevice() = 0;
  // Called on a request that passed CheckCommonLimits; returns the negotiation.
  virtual Negotiation ValidateConfig(const CaptureConfig& requested) const = 0;
  virtual Status ApplyConfig(const CaptureConfig& negotiated) = 0;
  virtual Status StartDevice() = 0;
  virtual Status StopDevice() = 0;
  virtual void CloseDevice() = 0;
  virtual Result<Frame> WaitDeviceFrame(int timeout_ms) = 0;
  virtual Status SendTrigger();
  // Counters kept by the device side (failures, underruns, packets); merged into stats().
  virtual StreamStats DeviceStats() const { return {}; }

 private:
  Status Require(DeviceState wanted, const char* call) const;
  Status RequireConfigurable(const char* call) const;
  Negotiation Negotiate(const CaptureConfig& requested) const;

  std::string uri_;
  DeviceState state_ = DeviceState::kClosed;
  CaptureConfig config_;
  StreamStats reader_stats_;  // completed, timeouts: counted here, on the owner thread
};

}  // namespace omnipolar::capture
