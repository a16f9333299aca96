// The adapter boundary of the libcamera backend: the libcamera calls it makes, behind two small
// interfaces written without libcamera types, so that the backend's logic (negotiation,
// pixel-format mapping, request recycling, completion -> frame, cancellation, removal) runs
// against a double in tests and against libcamera itself (libcamera_system.h) unchanged.
//
// Conventions: int results are 0 (or a count) on success and a negative errno on failure, as
// libcamera returns them. Pixel formats are DRM fourccs with modifier 0 (the value of
// libcamera::PixelFormat::fourcc(); see libcamera_formats.h). Times in microseconds and
// nanoseconds as named.
//
// Threading: the owner thread calls every method. LibcameraCallbacks run on libcamera's own
// thread (the CameraManager's), never the owner's; the backend only queues frames there. Stop()
// returns after every pending request has completed (cancelled), so no callback runs after it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace omnipolar::capture {

// libcamera::StreamRole.
enum class LibcameraRole { kRaw, kStillCapture, kVideoRecording, kViewfinder };
const char* LibcameraRoleName(LibcameraRole role);

// libcamera::CameraConfiguration::Status.
enum class LibcameraValidity { kValid, kAdjusted, kInvalid };

// One stream's configuration, in (request) and out (what validate() made of it).
struct LibcameraStreamConfig {
  LibcameraRole role = LibcameraRole::kViewfinder;
  int width = 0;  // 0 in: the role's default size
  int height = 0;
  std::uint32_t fourcc = 0;  // 0 in: the role's default format; out: 0 if not plain
  int buffer_count = 0;      // 0 in: the role's default
  // Out only.
  std::uint32_t stride_bytes = 0;
  std::uint32_t frame_size_bytes = 0;
  std::vector<std::uint32_t> offered_fourccs;  // what the stream can deliver (StreamFormats)
};

struct LibcameraRange {
  double min = 0.0;
  double max = 0.0;
};

// The controls the camera offers that the backend uses (libcamera::Camera::controls()).
struct LibcameraControlLimits {
  std::optional<LibcameraRange> exposure_time_us;   // controls::ExposureTime
  std::optional<LibcameraRange> analogue_gain;      // controls::AnalogueGain, linear
  std::optional<LibcameraRange> frame_duration_us;  // controls::FrameDurationLimits
};

// Controls given to Camera::start().
struct LibcameraStartControls {
  std::optional<std::int32_t> exposure_time_us;  // also sets AeEnable = false
  std::optional<float> analogue_gain;
  std::optional<std::int64_t> frame_duration_us;  // both FrameDurationLimits bounds
};

// A completed request (libcamera::Camera::requestCompleted), flattened.
struct LibcameraCompletion {
  enum class FrameStatus { kSuccess, kError, kCancelled };  // libcamera::FrameMetadata::Status
  std::uint64_t cookie = 0;        // which request: pass it to Queue to recycle it
  bool request_cancelled = false;  // Request::RequestCancelled
  FrameStatus frame_status = FrameStatus::kSuccess;
  std::uint32_t sequence = 0;              // FrameMetadata::sequence
  std::uint64_t timestamp_ns = 0;          // FrameMetadata::timestamp (CLOCK_MONOTONIC)
  const std::uint8_t* data = nullptr;      // plane 0, mapped; valid during the callback only
  std::size_t bytes_used = 0;              // FrameMetadata plane 0 bytesused
  std::optional<double> exposure_time_us;  // the request's metadata, when reported
  std::optional<double> analogue_gain;
};

struct LibcameraCallbacks {
  std::function<void(const LibcameraCompletion&)> completed;
  std::function<void()> disconnected;  // libcamera::Camera::disconnected: the camera is gone
};

// One camera, the way the backend drives it: Acquire, Validate / Configure, SetCallbacks,
// AllocateBuffers (FrameBufferAllocator, one request per buffer with cookie = its index),
// Start, Queue each request, ... Queue on completion ..., Stop, FreeBuffers, Release.
class LibcameraCamera {
 public:
  virtual ~LibcameraCamera() = default;
  virtual std::string id() const = 0;
  virtual std::string model() const = 0;  // properties::Model, or the id
  virtual LibcameraControlLimits limits() const = 0;

  virtual int Acquire() = 0;   // -EBUSY: another user has it
  virtual void Release() = 0;  // also drops the callbacks
  // generateConfiguration({role}), the request applied, validate(); *config gets the result.
  // Changes nothing on the camera.
  virtual LibcameraValidity Validate(LibcameraStreamConfig* config) = 0;
  // The same, then Camera::configure(); -EINVAL when validate() says invalid.
  virtual int Configure(LibcameraStreamConfig* config) = 0;
  virtual void SetCallbacks(LibcameraCallbacks callbacks) = 0;
  virtual int AllocateBuffers() = 0;  // the number of requests, or < 0
  virtual int Start(const LibcameraStartControls& controls) = 0;
  virtual int Queue(std::uint64_t cookie) = 0;  // Request::reuse + queueRequest
  virtual int Stop() = 0;                       // pending requests complete cancelled
  virtual void FreeBuffers() = 0;
};

struct LibcameraCameraInfo {
  std::string id;
  std::string model;
};

// The camera manager.
class LibcameraProvider {
 public:
  struct Listing {
    std::vector<LibcameraCameraInfo> cameras;
    std::string reason;  // why the list is empty (or the manager did not start); else empty
  };
  virtual ~LibcameraProvider() = default;
  virtual Listing List() = 0;
  // The camera with this id, or nullptr when there is none.
  virtual std::unique_ptr<LibcameraCamera> Get(const std::string& id) = 0;
};

}  // namespace omnipolar::capture
