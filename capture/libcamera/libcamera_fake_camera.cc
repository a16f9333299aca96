#include "capture/libcamera/libcamera_fake_camera.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>

namespace omnipolar::capture::testing {
namespace {

class FakeHandle : public LibcameraCamera {
 public:
  explicit FakeHandle(std::shared_ptr<FakeLibcameraCamera> camera) : camera_(std::move(camera)) {}
  std::string id() const override { return camera_->settings().id; }
  std::string model() const override { return camera_->settings().model; }
  LibcameraControlLimits limits() const override { return camera_->settings().limits; }
  int Acquire() override { return camera_->Acquire(); }
  void Release() override { camera_->Release(); }
  LibcameraValidity Validate(LibcameraStreamConfig* config) override {
    return camera_->Validate(config);
  }
  int Configure(LibcameraStreamConfig* config) override { return camera_->Configure(config); }
  void SetCallbacks(LibcameraCallbacks callbacks) override {
    camera_->SetCallbacks(std::move(callbacks));
  }
  int AllocateBuffers() override { return camera_->AllocateBuffers(); }
  int Start(const LibcameraStartControls& controls) override { return camera_->Start(controls); }
  int Queue(std::uint64_t cookie) override { return camera_->Queue(cookie); }
  int Stop() override { return camera_->Stop(); }
  void FreeBuffers() override { camera_->FreeBuffers(); }

 private:
  std::shared_ptr<FakeLibcameraCamera> camera_;
};

int Bpp(std::uint32_t fourcc) {
  const int bpp = LibcameraBytesPerPixel(fourcc);
  return bpp > 0 ? bpp : 2;  // YUYV and the like
}

std::uint64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000u + ts.tv_nsec;
}

}  // namespace

FakeLibcameraCamera::FakeLibcameraCamera() : FakeLibcameraCamera(Settings{}) {}

FakeLibcameraCamera::FakeLibcameraCamera(Settings settings)
    : settings_(std::move(settings)), worker_([this] { Run(); }) {}

FakeLibcameraCamera::~FakeLibcameraCamera() {
  {
    std::lock_guard lock(mutex_);
    shutdown_ = true;
  }
  changed_.notify_all();
  worker_.join();
}

std::unique_ptr<LibcameraCamera> FakeLibcameraCamera::NewHandle() {
  return std::make_unique<FakeHandle>(shared_from_this());
}

void FakeLibcameraCamera::Emit(const LibcameraCompletion& c) {
  std::lock_guard lock(callback_mutex_);
  if (callbacks_.completed) callbacks_.completed(c);
}

// The "CameraManager thread": completes requests, cancels them on Stop, reports removal.
void FakeLibcameraCamera::Run() {
  std::unique_lock lock(mutex_);
  for (;;) {
    changed_.wait(lock, [&] {
      return shutdown_ || cancel_pending_ || disconnect_pending_ ||
             (started_ && !deliveries_.empty() && !queue_.empty());
    });
    if (shutdown_) return;
    if (disconnect_pending_) {
      disconnect_pending_ = false;
      lock.unlock();
      {
        std::lock_guard cb(callback_mutex_);
        if (callbacks_.disconnected) callbacks_.disconnected();
      }
      lock.lock();
      continue;
    }
    if (cancel_pending_) {
      // Stop(): every request the camera holds completes, cancelled.
      while (!queue_.empty()) {
        LibcameraCompletion c;
        c.cookie = queue_.front();
        queue_.pop_front();
        buffers_[c.cookie].queued = false;
        c.request_cancelled = true;
        c.frame_status = LibcameraCompletion::FrameStatus::kCancelled;
        ++completed_;
        lock.unlock();
        Emit(c);
        lock.lock();
      }
      cancel_pending_ = false;
      changed_.notify_all();
      continue;
    }
    Delivery d = std::move(deliveries_.front());
    deliveries_.pop_front();
    LibcameraCompletion c;
    c.cookie = queue_.front();
    queue_.pop_front();
    Buffer& b = buffers_[c.cookie];
    b.queued = false;
    if (!d.payload.empty()) {
      std::memcpy(b.memory.data(), d.payload.data(), std::min(d.payload.size(), b.memory.size()));
    }
    next_sequence_ += d.sequence_skip;
    c.sequence = next_sequence_++;
    c.timestamp_ns = d.timestamp_ns ? d.timestamp_ns : MonotonicNs();
    c.request_cancelled = d.cancel_request;
    c.frame_status = d.cancel_request ? LibcameraCompletion::FrameStatus::kCancelled : d.status;
    c.data = b.memory.data();
    c.bytes_used = std::min(d.bytes_used.value_or(d.payload.size()), b.memory.size());
    c.exposure_time_us = d.exposure_time_us;
    c.analogue_gain = d.analogue_gain;
    ++completed_;
    emitting_ = true;
    lock.unlock();
    Emit(c);
    lock.lock();
    emitting_ = false;
    changed_.notify_all();
  }
}

LibcameraValidity FakeLibcameraCamera::Validate(LibcameraStreamConfig* c) const {
  const std::vector<std::uint32_t>& offered =
      c->role == LibcameraRole::kRaw ? settings_.raw_formats : settings_.formats;
  c->offered_fourccs = offered;
  if (offered.empty()) return LibcameraValidity::kInvalid;
  bool adjusted = settings_.adjust_colour_space;
  if (c->fourcc == 0) {
    c->fourcc = offered.front();
  } else if (std::find(offered.begin(), offered.end(), c->fourcc) == offered.end()) {
    c->fourcc = offered.front();
    adjusted = true;
  }
  auto fit = [&](int& v, int def, int hi, int step) {
    if (v == 0) {
      v = def;
      return;
    }
    const int fitted = std::clamp(v, settings_.min_size, hi) / step * step;
    adjusted = adjusted || fitted != v;
    v = fitted;
  };
  fit(c->width, settings_.default_width, settings_.max_width, settings_.width_step);
  fit(c->height, settings_.default_height, settings_.max_height, settings_.height_step);
  if (c->buffer_count == 0) {
    c->buffer_count = settings_.default_buffers;
  } else if (c->buffer_count > settings_.max_buffers) {
    c->buffer_count = settings_.max_buffers;
    adjusted = true;
  }
  const std::uint32_t a = settings_.row_alignment;
  c->stride_bytes = (static_cast<std::uint32_t>(c->width * Bpp(c->fourcc)) + a - 1) / a * a;
  c->frame_size_bytes = c->stride_bytes * static_cast<std::uint32_t>(c->height);
  return adjusted ? LibcameraValidity::kAdjusted : LibcameraValidity::kValid;
}

int FakeLibcameraCamera::Acquire() {
  std::lock_guard lock(mutex_);
  if (disconnected_) return -ENODEV;
  if (acquired_) return -EBUSY;
  acquired_ = true;
  return 0;
}

void FakeLibcameraCamera::Release() {
  {
    std::lock_guard cb(callback_mutex_);  // waits for a callback that runs now
    callbacks_ = {};
  }
  std::lock_guard lock(mutex_);
  acquired_ = false;
  configured_.reset();
}

int FakeLibcameraCamera::Configure(LibcameraStreamConfig* config) {
  if (Validate(config) == LibcameraValidity::kInvalid) return -EINVAL;
  std::lock_guard lock(mutex_);
  if (disconnected_) return -ENODEV;
  if (!acquired_ || started_) return -EACCES;
  if (!buffers_.empty()) return -EBUSY;
  configured_ = *config;
  return 0;
}

void FakeLibcameraCamera::SetCallbacks(LibcameraCallbacks callbacks) {
  std::lock_guard cb(callback_mutex_);
  callbacks_ = std::move(callbacks);
}

int FakeLibcameraCamera::AllocateBuffers() {
  std::lock_guard lock(mutex_);
  if (disconnected_) return -ENODEV;
  if (!configured_ || started_) return -EACCES;
  buffers_.assign(static_cast<std::size_t>(configured_->buffer_count), Buffer{});
  for (Buffer& b : buffers_) b.memory.assign(configured_->frame_size_bytes, 0);
  return static_cast<int>(buffers_.size());
}

int FakeLibcameraCamera::Start(const LibcameraStartControls& controls) {
  std::lock_guard lock(mutex_);
  if (disconnected_) return -ENODEV;
  if (buffers_.empty() || started_) return -EACCES;
  start_controls_ = controls;
  started_ = true;
  next_sequence_ = 0;
  return 0;
}

int FakeLibcameraCamera::Queue(std::uint64_t cookie) {
  {
    std::lock_guard lock(mutex_);
    if (disconnected_) {
      ++refused_queues_;
      return -ENODEV;
    }
    if (!started_ || cookie >= buffers_.size() || buffers_[cookie].queued) {
      ++refused_queues_;
      return started_ ? -EINVAL : -EACCES;
    }
    buffers_[cookie].queued = true;
    queue_.push_back(cookie);
    ++queue_calls_;
  }
  changed_.notify_all();
  return 0;
}

int FakeLibcameraCamera::Stop() {
  std::unique_lock lock(mutex_);
  if (!started_) return 0;
  started_ = false;
  if (disconnected_) {
    queue_.clear();
    for (Buffer& b : buffers_) b.queued = false;
    return -ENODEV;
  }
  cancel_pending_ = true;
  changed_.notify_all();
  changed_.wait(lock, [&] { return !cancel_pending_ || shutdown_; });
  return 0;
}

void FakeLibcameraCamera::FreeBuffers() {
  std::lock_guard lock(mutex_);
  buffers_.clear();
  queue_.clear();
}

void FakeLibcameraCamera::Deliver(Delivery delivery) {
  {
    std::lock_guard lock(mutex_);
    deliveries_.push_back(std::move(delivery));
  }
  changed_.notify_all();
}

void FakeLibcameraCamera::Disconnect() {
  {
    std::lock_guard lock(mutex_);
    disconnected_ = true;
    disconnect_pending_ = true;
  }
  changed_.notify_all();
}

bool FakeLibcameraCamera::acquired() const {
  std::lock_guard lock(mutex_);
  return acquired_;
}
bool FakeLibcameraCamera::started() const {
  std::lock_guard lock(mutex_);
  return started_;
}
int FakeLibcameraCamera::allocated() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(buffers_.size());
}
int FakeLibcameraCamera::queued() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(queue_.size());
}
int FakeLibcameraCamera::queue_calls() const {
  std::lock_guard lock(mutex_);
  return queue_calls_;
}
int FakeLibcameraCamera::refused_queues() const {
  std::lock_guard lock(mutex_);
  return refused_queues_;
}
int FakeLibcameraCamera::completed() const {
  std::lock_guard lock(mutex_);
  return completed_;
}
LibcameraStreamConfig FakeLibcameraCamera::configured() const {
  std::lock_guard lock(mutex_);
  return configured_.value_or(LibcameraStreamConfig{});
}
LibcameraStartControls FakeLibcameraCamera::start_controls() const {
  std::lock_guard lock(mutex_);
  return start_controls_;
}

bool FakeLibcameraCamera::WaitDelivered(int timeout_ms) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                           [&] { return deliveries_.empty() && !emitting_; });
}

LibcameraProvider::Listing FakeLibcameraProvider::List() {
  Listing listing;
  for (const auto& c : cameras) listing.cameras.push_back({c->settings().id, c->settings().model});
  if (listing.cameras.empty()) listing.reason = reason;
  return listing;
}

std::unique_ptr<LibcameraCamera> FakeLibcameraProvider::Get(const std::string& id) {
  for (const auto& c : cameras) {
    if (c->settings().id == id) return c->NewHandle();
  }
  return nullptr;
}

}  // namespace omnipolar::capture::testing
