#include "capture/libcamera/libcamera_system.h"

#include <libcamera/camera.h>
#include <libcamera/camera_manager.h>
#include <libcamera/control_ids.h>
#include <libcamera/controls.h>
#include <libcamera/framebuffer.h>
#include <libcamera/framebuffer_allocator.h>
#include <libcamera/property_ids.h>
#include <libcamera/request.h>
#include <libcamera/stream.h>
#include <sys/mman.h>

#include <cerrno>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>

namespace omnipolar::capture {
namespace {

namespace lc = libcamera;

// ---- the shared CameraManager ----

// weak_ptr expiry is not enough: the last owner's deleter may still be destroying the old
// manager when another thread finds the weak_ptr expired, and a second CameraManager (its
// IPAManager) while the first lives aborts the process. `g_alive` is cleared only after the
// old manager is gone, and a new one is made only then.
std::mutex g_manager_mutex;
std::condition_variable g_manager_gone;
std::weak_ptr<lc::CameraManager> g_manager;
bool g_alive = false;

void QuietLibcameraLogs() {
  if (std::getenv("LIBCAMERA_LOG_LEVELS") == nullptr &&
      std::getenv("LIBCAMERA_LOG_FILE") == nullptr) {
    setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
  }
}

bool HasMediaDevices() {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    if (entry.path().filename().string().rfind("media", 0) == 0) return true;
  }
  return false;
}

std::string NoMediaNote() {
  return HasMediaDevices() ? "" : ": no /dev/media* device on this machine";
}

struct ManagerRef {
  std::shared_ptr<lc::CameraManager> manager;
  std::string reason;  // why there is none
};

void DestroyManager(lc::CameraManager* manager) {
  delete manager;  // ~CameraManager stops it; outside the lock, which AcquireManager may hold
  {
    std::lock_guard lock(g_manager_mutex);
    g_alive = false;
  }
  g_manager_gone.notify_all();
}

ManagerRef AcquireManager() {
  std::unique_lock lock(g_manager_mutex);
  if (std::shared_ptr<lc::CameraManager> m = g_manager.lock()) return {m, ""};
  g_manager_gone.wait(lock, [] { return !g_alive; });
  QuietLibcameraLogs();
  auto manager = std::make_unique<lc::CameraManager>();
  if (const int r = manager->start(); r < 0) {
    // Destroyed here by the unique_ptr, under the lock: no other manager exists meanwhile.
    return {nullptr, "libcamera's CameraManager did not start (" + std::string(std::strerror(-r)) +
                         ")" + NoMediaNote()};
  }
  std::shared_ptr<lc::CameraManager> shared(manager.release(), DestroyManager);
  g_manager = shared;
  g_alive = true;
  return {shared, ""};
}

std::string ModelOf(const lc::Camera& camera) {
  std::optional<std::string> model = camera.properties().get(lc::properties::Model);
  return model && !model->empty() ? *model : camera.id();
}

lc::StreamRole ToRole(LibcameraRole role) {
  switch (role) {
    case LibcameraRole::kRaw:
      return lc::StreamRole::Raw;
    case LibcameraRole::kStillCapture:
      return lc::StreamRole::StillCapture;
    case LibcameraRole::kVideoRecording:
      return lc::StreamRole::VideoRecording;
    case LibcameraRole::kViewfinder:
      break;
  }
  return lc::StreamRole::Viewfinder;
}

std::optional<double> ToDouble(const lc::ControlValue& v) {
  if (v.isNone()) return std::nullopt;
  if (v.isArray()) {
    if (v.type() == lc::ControlTypeInteger64) {
      const auto span = v.get<lc::Span<const std::int64_t>>();
      if (!span.empty()) return static_cast<double>(span[0]);
    }
    return std::nullopt;
  }
  switch (v.type()) {
    case lc::ControlTypeInteger32:
      return v.get<std::int32_t>();
    case lc::ControlTypeInteger64:
      return static_cast<double>(v.get<std::int64_t>());
    case lc::ControlTypeFloat:
      return v.get<float>();
    default:
      return std::nullopt;
  }
}

// ---- one camera ----

class SystemCamera : public LibcameraCamera {
 public:
  SystemCamera(std::shared_ptr<lc::CameraManager> manager, std::shared_ptr<lc::Camera> camera)
      : manager_(std::move(manager)), camera_(std::move(camera)) {}
  ~SystemCamera() override { Release(); }

  std::string id() const override { return camera_->id(); }
  std::string model() const override { return ModelOf(*camera_); }

  LibcameraControlLimits limits() const override {
    const lc::ControlInfoMap& info = camera_->controls();
    auto range = [&](const lc::ControlId& id) -> std::optional<LibcameraRange> {
      auto it = info.find(id.id());
      if (it == info.end()) return std::nullopt;
      const std::optional<double> lo = ToDouble(it->second.min());
      const std::optional<double> hi = ToDouble(it->second.max());
      if (!lo || !hi || *hi < *lo) return std::nullopt;
      return LibcameraRange{*lo, *hi};
    };
    LibcameraControlLimits l;
    l.exposure_time_us = range(lc::controls::ExposureTime);
    l.analogue_gain = range(lc::controls::AnalogueGain);
    l.frame_duration_us = range(lc::controls::FrameDurationLimits);
    return l;
  }

  int Acquire() override {
    const int r = camera_->acquire();
    if (r < 0) return r;
    acquired_ = true;
    camera_->requestCompleted.connect(this, &SystemCamera::OnRequestCompleted);
    camera_->disconnected.connect(this, &SystemCamera::OnDisconnected);
    return 0;
  }

  void Release() override {
    if (!acquired_) return;
    if (running_) Stop();
    camera_->requestCompleted.disconnect(this);
    camera_->disconnected.disconnect(this);
    {
      std::lock_guard lock(callbacks_mutex_);  // waits for a callback that runs now
      callbacks_ = {};
    }
    FreeBuffers();
    config_.reset();
    stream_ = nullptr;
    camera_->release();
    acquired_ = false;
  }

  LibcameraValidity Validate(LibcameraStreamConfig* config) override {
    std::unique_ptr<lc::CameraConfiguration> c = Build(*config);
    if (!c) return LibcameraValidity::kInvalid;
    const lc::CameraConfiguration::Status status = c->validate();
    CopyBack(c->at(0), config);
    switch (status) {
      case lc::CameraConfiguration::Valid:
        return LibcameraValidity::kValid;
      case lc::CameraConfiguration::Adjusted:
        return LibcameraValidity::kAdjusted;
      case lc::CameraConfiguration::Invalid:
        break;
    }
    return LibcameraValidity::kInvalid;
  }

  int Configure(LibcameraStreamConfig* config) override {
    std::unique_ptr<lc::CameraConfiguration> c = Build(*config);
    if (!c || c->validate() == lc::CameraConfiguration::Invalid) return -EINVAL;
    if (const int r = camera_->configure(c.get()); r < 0) return r;
    CopyBack(c->at(0), config);
    stream_ = c->at(0).stream();
    config_ = std::move(c);
    return 0;
  }

  void SetCallbacks(LibcameraCallbacks callbacks) override {
    std::lock_guard lock(callbacks_mutex_);
    callbacks_ = std::move(callbacks);
  }

  int AllocateBuffers() override {
    if (stream_ == nullptr) return -EINVAL;
    FreeBuffers();
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (const int r = allocator_->allocate(stream_); r < 0) {
      allocator_.reset();
      return r;
    }
    const std::vector<std::unique_ptr<lc::FrameBuffer>>& buffers = allocator_->buffers(stream_);
    for (std::size_t i = 0; i < buffers.size(); ++i) {
      maps_.push_back(Map(*buffers[i]));
      std::unique_ptr<lc::Request> request = camera_->createRequest(i);
      if (!request) {
        FreeBuffers();
        return -ENOMEM;
      }
      if (const int r = request->addBuffer(stream_, buffers[i].get()); r < 0) {
        FreeBuffers();
        return r;
      }
      requests_.push_back(std::move(request));
    }
    return static_cast<int>(requests_.size());
  }

  int Start(const LibcameraStartControls& controls) override {
    lc::ControlList list(lc::controls::controls);
    if (controls.exposure_time_us) {
      list.set(lc::controls::AeEnable, false);
      list.set(lc::controls::ExposureTime, *controls.exposure_time_us);
    }
    if (controls.analogue_gain) list.set(lc::controls::AnalogueGain, *controls.analogue_gain);
    if (controls.frame_duration_us) {
      const std::int64_t d = *controls.frame_duration_us;
      list.set(lc::controls::FrameDurationLimits, {d, d});
    }
    const int r = camera_->start(&list);
    running_ = r == 0;
    return r;
  }

  int Queue(std::uint64_t cookie) override {
    if (cookie >= requests_.size()) return -EINVAL;
    lc::Request* request = requests_[cookie].get();
    request->reuse(lc::Request::ReuseBuffers);
    return camera_->queueRequest(request);
  }

  int Stop() override {
    if (!running_) return 0;
    running_ = false;
    return camera_->stop();
  }

  void FreeBuffers() override {
    requests_.clear();
    for (const Mapping& m : maps_) {
      if (m.base != nullptr) munmap(m.base, m.length);
    }
    maps_.clear();
    if (allocator_ && stream_ != nullptr) allocator_->free(stream_);
    allocator_.reset();
  }

 private:
  struct Mapping {
    void* base = nullptr;
    std::size_t length = 0;
    const std::uint8_t* data = nullptr;
  };

  static Mapping Map(const lc::FrameBuffer& buffer) {
    Mapping m;
    if (buffer.planes().empty()) return m;
    const lc::FrameBuffer::Plane& plane = buffer.planes()[0];
    const std::size_t offset =
        plane.offset == lc::FrameBuffer::Plane::kInvalidOffset ? 0 : plane.offset;
    m.length = offset + plane.length;
    void* base = mmap(nullptr, m.length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
    if (base == MAP_FAILED) return {};
    m.base = base;
    m.data = static_cast<const std::uint8_t*>(base) + offset;
    return m;
  }

  std::unique_ptr<lc::CameraConfiguration> Build(const LibcameraStreamConfig& in) {
    std::unique_ptr<lc::CameraConfiguration> c = camera_->generateConfiguration({ToRole(in.role)});
    if (!c || c->empty()) return nullptr;
    lc::StreamConfiguration& s = c->at(0);
    if (in.fourcc != 0) s.pixelFormat = lc::PixelFormat(in.fourcc);
    if (in.width > 0) s.size.width = static_cast<unsigned int>(in.width);
    if (in.height > 0) s.size.height = static_cast<unsigned int>(in.height);
    if (in.buffer_count > 0) s.bufferCount = static_cast<unsigned int>(in.buffer_count);
    return c;
  }

  static void CopyBack(const lc::StreamConfiguration& s, LibcameraStreamConfig* out) {
    out->width = static_cast<int>(s.size.width);
    out->height = static_cast<int>(s.size.height);
    // A format with a modifier (packed CSI-2, IPU3) is not plain memory: report it as 0.
    out->fourcc = s.pixelFormat.modifier() == 0 ? s.pixelFormat.fourcc() : 0;
    out->buffer_count = static_cast<int>(s.bufferCount);
    out->stride_bytes = s.stride;
    out->frame_size_bytes = s.frameSize;
    out->offered_fourccs.clear();
    for (const lc::PixelFormat& f : s.formats().pixelformats()) {
      if (f.modifier() == 0) out->offered_fourccs.push_back(f.fourcc());
    }
  }

  // libcamera's thread.
  void OnRequestCompleted(lc::Request* request) {
    std::lock_guard lock(callbacks_mutex_);
    if (!callbacks_.completed) return;
    LibcameraCompletion c;
    c.cookie = request->cookie();
    c.request_cancelled = request->status() == lc::Request::RequestCancelled;
    c.frame_status = LibcameraCompletion::FrameStatus::kError;
    if (lc::FrameBuffer* buffer = stream_ ? request->findBuffer(stream_) : nullptr) {
      const lc::FrameMetadata& md = buffer->metadata();
      switch (md.status) {
        case lc::FrameMetadata::FrameSuccess:
          c.frame_status = LibcameraCompletion::FrameStatus::kSuccess;
          break;
        case lc::FrameMetadata::FrameError:
          c.frame_status = LibcameraCompletion::FrameStatus::kError;
          break;
        case lc::FrameMetadata::FrameCancelled:
          c.frame_status = LibcameraCompletion::FrameStatus::kCancelled;
          break;
      }
      c.sequence = md.sequence;
      c.timestamp_ns = md.timestamp;
      if (!md.planes().empty()) c.bytes_used = md.planes()[0].bytesused;
      if (c.cookie < maps_.size()) c.data = maps_[c.cookie].data;
    }
    if (std::optional<std::int32_t> e = request->metadata().get(lc::controls::ExposureTime)) {
      c.exposure_time_us = *e;
    }
    if (std::optional<float> g = request->metadata().get(lc::controls::AnalogueGain)) {
      c.analogue_gain = *g;
    }
    callbacks_.completed(c);
  }

  void OnDisconnected() {
    std::lock_guard lock(callbacks_mutex_);
    if (callbacks_.disconnected) callbacks_.disconnected();
  }

  // Declared first, destroyed last: a camera must not outlive its manager.
  std::shared_ptr<lc::CameraManager> manager_;
  std::shared_ptr<lc::Camera> camera_;
  bool acquired_ = false;
  bool running_ = false;
  std::unique_ptr<lc::CameraConfiguration> config_;
  lc::Stream* stream_ = nullptr;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::vector<Mapping> maps_;
  std::mutex callbacks_mutex_;
  LibcameraCallbacks callbacks_;
};

// ---- the provider ----

class SystemProvider : public LibcameraProvider {
 public:
  Listing List() override {
    Listing listing;
    ManagerRef ref = AcquireManager();
    if (!ref.manager) {
      listing.reason = ref.reason;
      return listing;
    }
    for (const std::shared_ptr<lc::Camera>& camera : ref.manager->cameras()) {
      listing.cameras.push_back({camera->id(), ModelOf(*camera)});
    }
    if (listing.cameras.empty()) {
      listing.reason = "libcamera " + lc::CameraManager::version() + " lists no camera" +
                       (HasMediaDevices() ? ": its pipeline handlers match no /dev/media* device"
                                          : NoMediaNote());
    }
    return listing;
  }

  std::unique_ptr<LibcameraCamera> Get(const std::string& id) override {
    ManagerRef ref = AcquireManager();
    if (!ref.manager) return nullptr;
    std::shared_ptr<lc::Camera> camera = ref.manager->get(id);
    if (!camera) return nullptr;
    return std::make_unique<SystemCamera>(ref.manager, std::move(camera));
  }
};

}  // namespace

std::shared_ptr<LibcameraProvider> SystemLibcameraProvider() {
  return std::make_shared<SystemProvider>();
}

}  // namespace omnipolar::capture
