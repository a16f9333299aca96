#include "capture/libcamera/libcamera_backend.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>
#include <sstream>

#include "capture/frame_queue.h"
#include "capture/libcamera/libcamera_formats.h"
#include "capture/libcamera/libcamera_system.h"

namespace omnipolar::capture {
namespace {

// Rates within this relative distance of the request count as the request: a frame duration
// in whole microseconds cannot hit 30 Hz exactly.
constexpr double kRateTolerance = 1e-4;

std::string ErrorText(int negative_errno) { return std::strerror(-negative_errno); }

Status CameraStatus(const std::string& what, int negative_errno) {
  const std::string message = what + " failed: " + ErrorText(negative_errno);
  if (negative_errno == -ENODEV) return Status(ErrorCode::kDeviceLost, message);
  return Status(ErrorCode::kIoError, message);
}

bool Contains(const std::vector<std::uint32_t>& list, std::uint32_t value) {
  return std::find(list.begin(), list.end(), value) != list.end();
}

std::string FormatList(const std::vector<std::uint32_t>& list) {
  std::string out;
  for (std::uint32_t f : list) out += (out.empty() ? "" : ", ") + LibcameraFormatName(f);
  return out.empty() ? "none" : out;
}

std::string Size(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

const char* LibcameraRoleName(LibcameraRole role) {
  switch (role) {
    case LibcameraRole::kRaw:
      return "raw";
    case LibcameraRole::kStillCapture:
      return "still";
    case LibcameraRole::kVideoRecording:
      return "video";
    case LibcameraRole::kViewfinder:
      break;
  }
  return "viewfinder";
}

struct LibcameraBackend::Impl {
  struct Plan {
    LibcameraStreamConfig stream;
    LibcameraStartControls controls;
  };

  std::string uri;
  LibcameraOptions options;
  std::shared_ptr<LibcameraProvider> provider;
  std::unique_ptr<LibcameraCamera> camera;
  std::string model;
  LibcameraControlLimits limits;

  // Set by ApplyConfig, read on libcamera's thread only while streaming.
  bool applied = false;
  Plan plan;
  PixelFormat out = PixelFormat::kMono8;
  double exposure_us = 0.0, gain_db = 0.0;

  // Shared with libcamera's thread.
  std::mutex queue_mutex;
  std::shared_ptr<FrameQueue> queue;
  std::atomic<bool> stopping{true};
  std::atomic<int> in_flight{0};
  std::atomic<bool> disconnected{false};
  std::atomic<std::uint64_t> failures{0}, underruns{0};
  std::uint64_t dropped_before = 0;  // by queues of earlier streams
  // Touched on libcamera's thread while streaming, reset at Start when no callback runs.
  std::optional<std::uint32_t> first_sequence;
  std::uint32_t last_sequence = 0;

  std::shared_ptr<FrameQueue> Queue() {
    std::lock_guard lock(queue_mutex);
    return queue;
  }

  void Fail(Status status) {
    if (std::shared_ptr<FrameQueue> q = Queue()) q->Fail(std::move(status));
  }

  // ---- negotiation ----

  Negotiation MakePlan(const CaptureConfig& req, Plan* p) const {
    Negotiation n;
    n.config = req;
    if (req.trigger == TriggerMode::kSoftware) {
      Refuse(&n, "the libcamera backend has no software trigger (free-run only)");
    }
    if (req.offset_x != 0 || req.offset_y != 0) {
      Refuse(&n,
             "the libcamera backend has no region of interest: offset_x and offset_y must "
             "be 0");
    }
    const std::vector<std::uint32_t> candidates = LibcameraFormatsFor(req.pixel_format);
    if (candidates.empty()) {
      Refuse(&n, "the libcamera backend delivers Mono8, RGB8 or BayerRG8, not " +
                     std::string(PixelFormatName(req.pixel_format)));
    }
    if (n.validity == ConfigValidity::kInvalid) return n;

    const LibcameraRole role = options.role.value_or(req.pixel_format == PixelFormat::kBayerRG8
                                                         ? LibcameraRole::kRaw
                                                         : LibcameraRole::kViewfinder);
    std::optional<LibcameraStreamConfig> accepted;
    LibcameraValidity validity = LibcameraValidity::kValid;
    std::uint32_t asked = 0;
    std::vector<std::string> refusals;
    std::vector<std::uint32_t> offered;
    for (std::uint32_t fourcc : candidates) {
      LibcameraStreamConfig cfg;
      cfg.role = role;
      cfg.width = req.width;
      cfg.height = req.height;
      cfg.fourcc = fourcc;
      cfg.buffer_count = req.buffer_count;
      const LibcameraValidity v = camera->Validate(&cfg);
      offered = cfg.offered_fourccs;
      if (v == LibcameraValidity::kInvalid) {
        refusals.push_back("validate() refused " + LibcameraFormatName(fourcc) + " " +
                           Size(req.width, req.height) + " for the " + LibcameraRoleName(role) +
                           " role");
        continue;
      }
      if (!Contains(candidates, cfg.fourcc)) {
        refusals.push_back("asked for " + LibcameraFormatName(fourcc) + ", the camera offers " +
                           LibcameraFormatName(cfg.fourcc));
        continue;
      }
      accepted = cfg;
      validity = v;
      asked = fourcc;
      break;
    }
    if (!accepted) {
      std::string reason;
      for (const std::string& r : refusals) reason += (reason.empty() ? "" : "; ") + r;
      reason += " (the " + std::string(LibcameraRoleName(role)) + " stream offers " +
                FormatList(offered) + "; " + std::string(PixelFormatName(req.pixel_format)) +
                " needs one of " + FormatList(candidates) + ")";
      if (Contains(offered, kLibcameraYUYV) || Contains(offered, kLibcameraMJPEG)) {
        reason +=
            "; a UVC camera is better opened as v4l2:///dev/videoN, which decodes YUYV "
            "and MJPEG";
      }
      Refuse(&n, reason);
      return n;
    }
    const LibcameraStreamConfig& cfg = *accepted;
    bool explained = cfg.fourcc != asked;
    if (cfg.fourcc != candidates.front()) {
      n.notes.push_back("the camera delivers " + LibcameraFormatName(cfg.fourcc) +
                        ", converted to " + std::string(PixelFormatName(req.pixel_format)));
    }
    if (req.width > 0 && cfg.width != req.width) {
      Adjust(&n, "width " + std::to_string(req.width) + " -> " + std::to_string(cfg.width) +
                     " (libcamera)");
      explained = true;
    }
    if (req.height > 0 && cfg.height != req.height) {
      Adjust(&n, "height " + std::to_string(req.height) + " -> " + std::to_string(cfg.height) +
                     " (libcamera)");
      explained = true;
    }
    if (cfg.buffer_count > 0 && cfg.buffer_count != req.buffer_count) {
      Adjust(&n, "buffer_count " + std::to_string(req.buffer_count) + " -> " +
                     std::to_string(cfg.buffer_count) + " (libcamera)");
      n.config.buffer_count = cfg.buffer_count;
      explained = true;
    }
    if (validity == LibcameraValidity::kAdjusted && !explained) {
      Adjust(&n, "libcamera adjusted the stream configuration (colour space or alignment)");
    }
    n.config.width = cfg.width;
    n.config.height = cfg.height;
    p->stream = cfg;
    PlanControls(req, &n, p);
    return n;
  }

  void PlanControls(const CaptureConfig& req, Negotiation* n, Plan* p) const {
    if (req.frame_rate_hz > 0) {
      if (!limits.frame_duration_us) {
        Adjust(n, "frame_rate_hz -> 0: the camera has no controls::FrameDurationLimits");
        n->config.frame_rate_hz = 0.0;
      } else {
        const LibcameraRange& r = *limits.frame_duration_us;
        const double lo = std::ceil(r.min), hi = std::max(lo, std::floor(r.max));
        const std::int64_t d =
            static_cast<std::int64_t>(std::clamp(std::round(1e6 / req.frame_rate_hz), lo, hi));
        const double rate = 1e6 / static_cast<double>(d);
        if (std::abs(rate - req.frame_rate_hz) > kRateTolerance * req.frame_rate_hz) {
          std::ostringstream note;
          note << "frame_rate_hz " << req.frame_rate_hz << " -> " << rate << " (frame duration "
               << d << " us, the camera allows " << r.min << ".." << r.max << ")";
          Adjust(n, note.str());
          n->config.frame_rate_hz = rate;
        }
        p->controls.frame_duration_us = d;
      }
    }
    if (req.exposure_us) {
      if (!limits.exposure_time_us) {
        Adjust(n, "exposure_us unset: the camera has no controls::ExposureTime");
        n->config.exposure_us.reset();
      } else {
        const LibcameraRange& r = *limits.exposure_time_us;
        const double lo = std::ceil(r.min), hi = std::max(lo, std::floor(r.max));
        const double e = std::clamp(std::round(*req.exposure_us), lo, hi);
        if (e != *req.exposure_us) {
          std::ostringstream note;
          note << "exposure_us " << *req.exposure_us << " -> " << e << " (whole microseconds, "
               << "the camera allows " << r.min << ".." << r.max << ")";
          Adjust(n, note.str());
        }
        n->config.exposure_us = e;
        p->controls.exposure_time_us = static_cast<std::int32_t>(e);
      }
    }
    if (req.gain_db) {
      if (!limits.analogue_gain) {
        Adjust(n, "gain_db unset: the camera has no controls::AnalogueGain");
        n->config.gain_db.reset();
      } else {
        const LibcameraRange& r = *limits.analogue_gain;
        const double linear = std::clamp(std::pow(10.0, *req.gain_db / 20.0), std::max(r.min, 1e-6),
                                         std::max(r.max, 1e-6));
        const double db = 20.0 * std::log10(linear);
        if (std::abs(db - *req.gain_db) > 1e-6) {
          std::ostringstream note;
          note << "gain_db " << *req.gain_db << " -> " << db << " (analogue gain " << linear
               << "x, the camera allows " << r.min << ".." << r.max << "x)";
          Adjust(n, note.str());
        }
        n->config.gain_db = db;
        p->controls.analogue_gain = static_cast<float>(linear);
      }
    }
  }

  // ---- libcamera's thread ----

  void Requeue(std::uint64_t cookie) {
    ++in_flight;
    const int e = camera->Queue(cookie);
    if (e >= 0) return;
    --in_flight;
    if (stopping) return;
    Fail(e == -ENODEV
             ? Status(ErrorCode::kDeviceLost, "camera " + options.camera_id +
                                                  " is gone (queueRequest: " + ErrorText(e) + ")")
             : CameraStatus("queueRequest of request " + std::to_string(cookie), e));
  }

  void OnCompleted(const LibcameraCompletion& c) {
    if (stopping) return;  // Stop() cancels what is pending: neither a failure nor recycled
    --in_flight;
    using FrameStatus = LibcameraCompletion::FrameStatus;
    if (c.request_cancelled || c.frame_status == FrameStatus::kCancelled) {
      ++failures;
      if (in_flight <= 0) {
        Fail(Status(ErrorCode::kIoError,
                    "libcamera cancelled every request of the stream (pipeline error)"));
      }
      return;
    }
    if (!first_sequence) {
      first_sequence = c.sequence;
    } else {
      const std::uint32_t step = c.sequence - last_sequence;
      if (step > 1 && step < 0x80000000u) underruns += step - 1;
    }
    last_sequence = c.sequence;

    const LibcameraStreamConfig& s = plan.stream;
    const int bpp = LibcameraBytesPerPixel(s.fourcc);
    const std::size_t stride =
        s.stride_bytes ? s.stride_bytes : static_cast<std::size_t>(s.width) * bpp;
    const std::size_t needed = stride * (s.height - 1) + static_cast<std::size_t>(s.width) * bpp;
    if (c.frame_status != FrameStatus::kSuccess || c.data == nullptr || c.bytes_used < needed) {
      ++failures;
      Requeue(c.cookie);
      return;
    }
    Frame frame = ConvertLibcameraBuffer(c.data, stride, s.width, s.height, s.fourcc, out);
    frame.timestamp_ns = static_cast<std::int64_t>(c.timestamp_ns);
    frame.sequence = c.sequence - *first_sequence;
    frame.device_id = uri;
    frame.complete = true;
    frame.exposure_us = c.exposure_time_us.value_or(exposure_us);
    frame.gain_db =
        c.analogue_gain && *c.analogue_gain > 0 ? 20.0 * std::log10(*c.analogue_gain) : gain_db;
    // Recycle first: the pixels are copied, and the camera needs the buffer back soonest.
    Requeue(c.cookie);
    if (std::shared_ptr<FrameQueue> q = Queue()) q->Push(std::move(frame));
  }

  void OnDisconnected() {
    disconnected = true;
    Fail(Status(ErrorCode::kDeviceLost, "camera " + options.camera_id + " was removed"));
  }
};

LibcameraBackend::LibcameraBackend(std::string uri, LibcameraOptions options,
                                   std::shared_ptr<LibcameraProvider> provider)
    : Backend(uri), impl_(std::make_unique<Impl>()) {
  impl_->uri = std::move(uri);
  impl_->options = std::move(options);
  impl_->provider = std::move(provider);
}

LibcameraBackend::~LibcameraBackend() { Close(); }

std::string LibcameraBackend::model() const { return impl_->model; }

Status LibcameraBackend::OpenDevice() {
  Impl& m = *impl_;
  std::unique_ptr<LibcameraCamera> camera = m.provider->Get(m.options.camera_id);
  if (!camera) {
    const LibcameraProvider::Listing listing = m.provider->List();
    std::string there;
    for (const LibcameraCameraInfo& c : listing.cameras) {
      there += (there.empty() ? "" : ", ") + c.id;
    }
    if (there.empty()) there = "none" + (listing.reason.empty() ? "" : " (" + listing.reason + ")");
    return Status(ErrorCode::kNotFound,
                  "no libcamera camera '" + m.options.camera_id + "'; cameras: " + there);
  }
  if (const int e = camera->Acquire(); e < 0) {
    if (e == -EBUSY) {
      return Status(ErrorCode::kIoError,
                    "camera " + m.options.camera_id + " is in use by another process or backend");
    }
    return CameraStatus("Camera::acquire", e);
  }
  Impl* impl = impl_.get();
  // Release() drops these callbacks (waiting for one that runs), before impl_ can go away.
  camera->SetCallbacks({[impl](const LibcameraCompletion& c) { impl->OnCompleted(c); },
                        [impl] { impl->OnDisconnected(); }});
  m.model = camera->model();
  m.limits = camera->limits();
  m.camera = std::move(camera);
  m.disconnected = false;
  m.applied = false;
  return Status::Ok();
}

Negotiation LibcameraBackend::ValidateConfig(const CaptureConfig& requested) const {
  Impl::Plan plan;
  return impl_->MakePlan(requested, &plan);
}

Status LibcameraBackend::ApplyConfig(const CaptureConfig& negotiated) {
  Impl& m = *impl_;
  if (m.disconnected) {
    return Status(ErrorCode::kDeviceLost, "camera " + m.options.camera_id + " was removed");
  }
  Impl::Plan plan;
  const Negotiation n = m.MakePlan(negotiated, &plan);
  if (n.validity == ConfigValidity::kInvalid) {
    return Status(ErrorCode::kIoError,
                  "the camera no longer accepts the negotiated "
                  "configuration: " +
                      (n.notes.empty() ? "" : n.notes[0]));
  }
  LibcameraStreamConfig cfg = plan.stream;
  m.applied = false;
  if (const int e = m.camera->Configure(&cfg); e < 0) return CameraStatus("Camera::configure", e);
  if (cfg.width != plan.stream.width || cfg.height != plan.stream.height ||
      cfg.fourcc != plan.stream.fourcc) {
    return Status(ErrorCode::kIoError,
                  "Camera::configure made the stream " + LibcameraFormatName(cfg.fourcc) + " " +
                      Size(cfg.width, cfg.height) + " where validate() promised " +
                      LibcameraFormatName(plan.stream.fourcc) + " " +
                      Size(plan.stream.width, plan.stream.height));
  }
  plan.stream = cfg;
  m.plan = plan;
  m.out = negotiated.pixel_format;
  m.exposure_us = n.config.exposure_us.value_or(0.0);
  m.gain_db = n.config.gain_db.value_or(0.0);
  m.applied = true;
  return Status::Ok();
}

Status LibcameraBackend::StartDevice() {
  Impl& m = *impl_;
  if (m.disconnected) {
    return Status(ErrorCode::kDeviceLost, "camera " + m.options.camera_id + " was removed");
  }
  if (!m.applied) {
    return Status(ErrorCode::kWrongState,
                  "the last Configure failed after changing the camera: Configure again");
  }
  {
    std::lock_guard lock(m.queue_mutex);
    if (m.queue) m.dropped_before += m.queue->dropped();
    m.queue =
        std::make_shared<FrameQueue>(static_cast<std::size_t>(std::max(2, config().buffer_count)));
  }
  m.first_sequence.reset();
  m.in_flight = 0;
  const int count = m.camera->AllocateBuffers();
  if (count <= 0) {
    return count == 0 ? Status(ErrorCode::kIoError, "FrameBufferAllocator gave no buffers")
                      : CameraStatus("FrameBufferAllocator::allocate", count);
  }
  if (const int e = m.camera->Start(m.plan.controls); e < 0) {
    m.camera->FreeBuffers();
    return CameraStatus("Camera::start", e);
  }
  m.stopping = false;
  for (int i = 0; i < count; ++i) {
    ++m.in_flight;
    if (const int e = m.camera->Queue(static_cast<std::uint64_t>(i)); e < 0) {
      m.stopping = true;
      m.camera->Stop();
      m.camera->FreeBuffers();
      return CameraStatus("queueRequest of request " + std::to_string(i), e);
    }
  }
  return Status::Ok();
}

Status LibcameraBackend::StopDevice() {
  Impl& m = *impl_;
  m.stopping = true;
  const int e = m.camera->Stop();
  m.camera->FreeBuffers();
  if (e < 0 && e != -ENODEV) return CameraStatus("Camera::stop", e);
  return Status::Ok();
}

void LibcameraBackend::CloseDevice() {
  Impl& m = *impl_;
  if (!m.camera) return;
  m.camera->Release();
  m.camera.reset();
  m.applied = false;
}

Result<Frame> LibcameraBackend::WaitDeviceFrame(int timeout_ms) {
  std::shared_ptr<FrameQueue> q = impl_->Queue();
  if (!q) return Status(ErrorCode::kIoError, "no stream");
  return q->Pop(timeout_ms);
}

StreamStats LibcameraBackend::DeviceStats() const {
  StreamStats s;
  s.failures = impl_->failures;
  s.underruns = impl_->underruns;
  std::shared_ptr<FrameQueue> q = impl_->Queue();
  s.dropped = impl_->dropped_before + (q ? q->dropped() : 0);
  return s;
}

Result<LibcameraOptions> LibcameraOptionsFromUri(const DeviceUri& uri) {
  LibcameraOptions options;
  if (uri.target.empty()) {
    return Status(ErrorCode::kInvalidArgument,
                  "a libcamera URI names the camera: libcamera://<id> (see "
                  "omnipolar devices), got '" +
                      uri.text + "'");
  }
  options.camera_id = uri.target;
  for (const auto& [key, value] : uri.params) {
    if (key != "role") {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown libcamera URI parameter '" + key + "' (known: role)");
    }
    bool known = false;
    for (LibcameraRole r : {LibcameraRole::kRaw, LibcameraRole::kStillCapture,
                            LibcameraRole::kVideoRecording, LibcameraRole::kViewfinder}) {
      if (value == LibcameraRoleName(r)) {
        options.role = r;
        known = true;
      }
    }
    if (!known) {
      return Status(ErrorCode::kInvalidArgument,
                    "role must be viewfinder, video, still or raw, got '" + value + "'");
    }
  }
  return options;
}

std::string LibcameraUri(const std::string& camera_id) {
  std::string out = "libcamera://";
  for (char c : camera_id) {
    if (c == '%' || c == '?' || c == '&') {
      static const char kHex[] = "0123456789ABCDEF";
      out += '%';
      out += kHex[(static_cast<unsigned char>(c) >> 4) & 0xf];
      out += kHex[static_cast<unsigned char>(c) & 0xf];
    } else {
      out += c;
    }
  }
  return out;
}

Result<std::unique_ptr<Backend>> CreateLibcameraBackend(
    const DeviceUri& uri, std::shared_ptr<LibcameraProvider> provider) {
  Result<LibcameraOptions> options = LibcameraOptionsFromUri(uri);
  if (!options.ok()) return options.status();
  return std::unique_ptr<Backend>(
      new LibcameraBackend(uri.text, std::move(options.value()), std::move(provider)));
}

Result<std::unique_ptr<Backend>> CreateLibcameraBackend(const DeviceUri& uri) {
  return CreateLibcameraBackend(uri, SystemLibcameraProvider());
}

std::vector<DeviceInfo> ListLibcameraDevices(LibcameraProvider& provider) {
  std::vector<DeviceInfo> devices;
  for (const LibcameraCameraInfo& c : provider.List().cameras) {
    devices.push_back({LibcameraUri(c.id), "libcamera", c.model});
  }
  return devices;
}

std::vector<DeviceInfo> ListLibcameraDevices() {
  return ListLibcameraDevices(*SystemLibcameraProvider());
}

}  // namespace omnipolar::capture
