// libcamera://<id>: cameras through libcamera 0.0.x (Raspberry Pi and other CSI cameras, and
// whatever else its pipeline handlers support).
//
// URI: libcamera://<camera id>[?role=viewfinder|video|still|raw]. The id is libcamera's
// (Camera::id(), e.g. /base/soc/i2c0mux/i2c@1/imx477@1a), percent-encoded where it holds '%',
// '?' or '&'; ListLibcameraDevices gives the URIs. `role` picks the StreamRole of the one
// stream; by default Raw for BayerRG8 and Viewfinder otherwise.
//
// Negotiation: the request becomes a StreamConfiguration (size, pixel format, buffer count) of
// generateConfiguration({role}), and CameraConfiguration::validate() decides: Valid -> valid;
// Adjusted -> adjusted, with a note per change (a pixel format it changed to one that still gives
// the requested pixels is a note, not an adjustment; see libcamera_formats.h for the mapping);
// Invalid, or a format that cannot give the requested pixels -> invalid. On top:
//   - frame_rate_hz -> controls::FrameDurationLimits (both bounds 1e6 / rate us), clamped to the
//     camera's range (adjusted); 0 leaves the camera's own limits.
//   - exposure_us -> controls::ExposureTime with AeEnable = false, clamped; gain_db ->
//     controls::AnalogueGain = 10^(gain_db / 20), clamped. A camera without the control adjusts
//     the request to unset, with a note.
//   - no software trigger and no region of interest (offset_x/y != 0): invalid.
//
// Frames: on libcamera's thread each completed request is copied out of its mapped buffer into a
// new Frame, pushed into a FrameQueue (the oldest is dropped when the reader falls behind) and
// the request is queued again at once; WaitFrame pops from that queue. No user code runs on
// libcamera's thread. Timestamps are FrameMetadata::timestamp (CLOCK_MONOTONIC, ns); sequence
// counts from 0 at Start; gaps count as underruns.
//
// Failure modes: a frame that completes with FrameError or a short payload -> stats().failures,
// not delivered, request recycled. A request cancelled while streaming -> a failure, not
// recycled; when none is left in flight WaitFrame returns kIoError. Camera::disconnected (the
// camera was removed) -> kDeviceLost, and the base class closes the backend. A camera id that is
// absent -> kNotFound at Open, with the ids that are there (or the reason there are none).
//
// Threading: owner thread for every call; libcamera's thread only for completions.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"
#include "capture/device_uri.h"
#include "capture/libcamera/libcamera_camera.h"

namespace omnipolar::capture {

struct LibcameraOptions {
  std::string camera_id;
  std::optional<LibcameraRole> role;  // unset: by pixel format (above)
};

class LibcameraBackend : public Backend {
 public:
  LibcameraBackend(std::string uri, LibcameraOptions options,
                   std::shared_ptr<LibcameraProvider> provider);
  ~LibcameraBackend() override;
  std::string backend_name() const override { return "libcamera"; }
  std::string model() const override;

 protected:
  Status OpenDevice() override;
  Negotiation ValidateConfig(const CaptureConfig& requested) const override;
  Status ApplyConfig(const CaptureConfig& negotiated) override;
  Status StartDevice() override;
  Status StopDevice() override;
  void CloseDevice() override;
  Result<Frame> WaitDeviceFrame(int timeout_ms) override;
  StreamStats DeviceStats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

Result<LibcameraOptions> LibcameraOptionsFromUri(const DeviceUri& uri);
// "libcamera://" + the id, percent-encoded where the URI parser would split it.
std::string LibcameraUri(const std::string& camera_id);

// The backend over a given provider (tests) or over libcamera's CameraManager.
Result<std::unique_ptr<Backend>> CreateLibcameraBackend(
    const DeviceUri& uri, std::shared_ptr<LibcameraProvider> provider);
Result<std::unique_ptr<Backend>> CreateLibcameraBackend(const DeviceUri& uri);

std::vector<DeviceInfo> ListLibcameraDevices(LibcameraProvider& provider);
// What libcamera's CameraManager lists now; none (and no error) where it sees no camera.
std::vector<DeviceInfo> ListLibcameraDevices();

}  // namespace omnipolar::capture
