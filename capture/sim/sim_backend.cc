#include "capture/sim/sim_backend.h"

#include <time.h>

#include <Eigen/LU>
#include <array>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "capture/frame_queue.h"
#include "capture/sim/noncentral_renderer.h"
#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"

namespace omnipolar::capture {
namespace {

constexpr double kRotationTolerance = 1e-6;  // poses come from users and float code
constexpr int kMaxSide = 16384;
constexpr double kMaxNoise = 50.0;
constexpr std::size_t kPoseHistory = 256;
constexpr std::size_t kSparePerPool = 4;  // buffers kept for reuse beyond those in flight

SceneKind KindOf(SimOptions::Scene scene) {
  return scene == SimOptions::Scene::kCorridor ? SceneKind::kCorridor : SceneKind::kRoom;
}

std::string FormatVector(const Eigen::Vector3d& v) {
  std::ostringstream out;
  out << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return out.str();
}

Status CheckPose(SimOptions::Scene scene, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  if (!R.allFinite() || !t.allFinite()) {
    return Status(ErrorCode::kInvalidArgument, "pose R and t must be finite");
  }
  const double off = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (off > kRotationTolerance || !(R.determinant() > 0.0)) {
    std::ostringstream out;
    out << "pose R must be a rotation (|R^T R - I| <= " << kRotationTolerance
        << ", det +1), got |R^T R - I| = " << off << ", det = " << R.determinant();
    return Status(ErrorCode::kInvalidArgument, out.str());
  }
  const Scene::Bounds box = Scene::BoundsOf(KindOf(scene));
  if (!box.Contains(t)) {
    return Status(ErrorCode::kInvalidArgument,
                  "pose t " + FormatVector(t) + " mm must lie inside the scene's box " +
                      FormatVector(box.min_mm) + " .. " + FormatVector(box.max_mm) + " mm");
  }
  return Status::Ok();
}

// Frame buffers that return to the pool when the last Frame (or numpy view) holding them goes:
// a fresh megabyte per frame would cost page faults and zeroing at every one of hundreds of
// frames a second. The pool's state lives as long as any of its buffers.
class BufferPool {
 public:
  using Buffer = std::vector<std::uint8_t>;

  std::shared_ptr<Buffer> Acquire(std::size_t bytes) {
    std::unique_ptr<Buffer> buffer;
    {
      std::lock_guard lock(state_->mutex);
      while (!state_->free.empty() && !buffer) {
        buffer = std::move(state_->free.back());
        state_->free.pop_back();
        if (buffer->size() != bytes) buffer.reset();  // a buffer of an earlier configuration
      }
    }
    if (!buffer) buffer = std::make_unique<Buffer>(bytes);
    std::shared_ptr<State> state = state_;
    return std::shared_ptr<Buffer>(buffer.release(), [state](Buffer* b) {
      std::unique_ptr<Buffer> owned(b);
      std::lock_guard lock(state->mutex);
      if (state->free.size() < state->capacity) state->free.push_back(std::move(owned));
    });
  }

  void SetCapacity(std::size_t capacity) {
    std::lock_guard lock(state_->mutex);
    state_->capacity = capacity;
    if (state_->free.size() > capacity) state_->free.resize(capacity);
  }

 private:
  struct State {
    std::mutex mutex;
    std::vector<std::unique_ptr<Buffer>> free;
    std::size_t capacity = kSparePerPool;
  };
  std::shared_ptr<State> state_ = std::make_shared<State>();
};

struct PoseRecord {
  std::uint64_t sequence = ~0ULL;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

Result<double> ParseDouble(const std::string& key, const std::string& text, double lo, double hi) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size() || !std::isfinite(value) ||
      value < lo || value > hi) {
    std::ostringstream out;
    out << "sim:// parameter " << key << "=" << text << ": expected a number in [" << lo << ", "
        << hi << "]";
    return Status(ErrorCode::kInvalidArgument, out.str());
  }
  return value;
}

}  // namespace

struct SimBackend::Impl {
  SimOptions options;
  std::string uri;

  // Open .. Close.
  std::shared_ptr<const Scene> scene;
  std::unique_ptr<SceneRenderer> renderer;         // the exact truth: the central path
  std::unique_ptr<NonCentralRenderer> noncentral;  // any other truth
  CaptureConfig config;

  // Streaming: the render thread and what it shares with the owner.
  std::thread thread;
  std::unique_ptr<FrameQueue> queue;
  BufferPool buffers;
  std::mutex control_mutex;  // stop, pending_triggers
  std::condition_variable control;
  bool stop = false;
  std::uint64_t pending_triggers = 0;

  mutable std::mutex pose_mutex;  // R, t, history
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  std::array<PoseRecord, kPoseHistory> history;

  std::atomic<std::uint64_t> skipped_slots{0};  // paced slots missed while the machine stalled

  void RenderLoop();
  void Render(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::uint8_t* out,
              std::size_t stride, std::uint64_t sequence, double brightness) {
    if (noncentral) {
      noncentral->Render(R, t, out, stride, sequence, brightness);
    } else {
      renderer->Render(R, t, out, stride, sequence, brightness);
    }
  }
  // Waits until the next frame is due and returns its sequence number; nullopt when asked to
  // stop. Paced, frame k's exposure ends at start + k * period (*timestamp_ns, CLOCK_MONOTONIC)
  // and the wait ends no earlier than that; otherwise *timestamp_ns is 0 (stamped when done).
  std::optional<std::uint64_t> WaitForFrame(std::chrono::steady_clock::time_point start,
                                            std::uint64_t next, std::int64_t* timestamp_ns);
};

std::optional<std::uint64_t> SimBackend::Impl::WaitForFrame(
    std::chrono::steady_clock::time_point start, std::uint64_t next, std::int64_t* timestamp_ns) {
  *timestamp_ns = 0;
  std::unique_lock lock(control_mutex);
  if (config.trigger == TriggerMode::kSoftware) {
    control.wait(lock, [&] { return stop || pending_triggers > 0; });
    if (stop) return std::nullopt;
    --pending_triggers;
    return next;
  }
  if (config.frame_rate_hz <= 0.0) return stop ? std::nullopt : std::optional(next);
  // A paced stream keeps a fixed-rate camera's clock. A slot the renderer missed (a stall of a
  // busy machine) is skipped, not caught up in a burst: its sequence number stays unused and
  // counts as an underrun, as a real camera's exposure with no free buffer would.
  const std::chrono::duration<double> period(1.0 / config.frame_rate_hz);
  const auto due = [&](std::uint64_t k) {
    return start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                       period * static_cast<double>(k));
  };
  const auto late = std::chrono::steady_clock::now() - due(next);
  if (late > period) {
    const auto missed = static_cast<std::uint64_t>(late / period);
    skipped_slots += missed;
    next += missed;
  }
  // A wait on the condition, not a sleep, so that Stop() is not held up by a slow rate.
  control.wait_until(lock, due(next), [&] { return stop; });
  if (stop) return std::nullopt;
  *timestamp_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(due(next).time_since_epoch()).count();
  return next;
}

void SimBackend::Impl::RenderLoop() {
  const PixelFormat format = config.pixel_format;
  const int width = options.width, height = options.height;
  const double exposure_us = config.exposure_us.value_or(kReferenceExposureUs);
  const double gain_db = config.gain_db.value_or(0.0);
  const double brightness = exposure_us / kReferenceExposureUs * std::pow(10.0, gain_db / 20.0);
  std::vector<std::uint8_t> grey;  // RGB8: the grey image, replicated afterwards
  if (format == PixelFormat::kRGB8) grey.resize(static_cast<std::size_t>(width) * height);
  // steady_clock is CLOCK_MONOTONIC here, the clock of every frame's timestamp.
  const auto start = std::chrono::steady_clock::now();
  try {
    for (std::uint64_t next = 0;;) {
      std::int64_t due_ns = 0;
      const std::optional<std::uint64_t> slot = WaitForFrame(start, next, &due_ns);
      if (!slot) return;
      const std::uint64_t sequence = *slot;
      next = sequence + 1;
      Eigen::Matrix3d R_now;
      Eigen::Vector3d t_now;
      {
        std::lock_guard lock(pose_mutex);
        R_now = R;
        t_now = t;
        history[sequence % kPoseHistory] = {sequence, R, t};
      }
      Frame frame;
      frame.width = width;
      frame.height = height;
      frame.format = format;
      frame.stride_bytes = static_cast<std::size_t>(width) * BytesPerPixel(format);
      frame.buffer = buffers.Acquire(frame.size_bytes());
      frame.data = frame.buffer->data();
      if (format == PixelFormat::kRGB8) {
        Render(R_now, t_now, grey.data(), width, sequence, brightness);
        for (std::size_t k = 0; k < grey.size(); ++k) {
          frame.data[3 * k] = frame.data[3 * k + 1] = frame.data[3 * k + 2] = grey[k];
        }
      } else {
        Render(R_now, t_now, frame.data, frame.stride_bytes, sequence, brightness);
      }
      // The end of the "exposure": its slot when paced, else when the image is complete.
      frame.timestamp_ns = due_ns != 0 ? due_ns : MonotonicNowNs();
      frame.sequence = sequence;
      frame.device_id = uri;
      frame.complete = true;
      frame.exposure_us = exposure_us;
      frame.gain_db = gain_db;
      queue->Push(std::move(frame));
    }
  } catch (const std::exception& e) {
    // Nothing in the loop is expected to throw but an allocation; the reader hears of it.
    queue->Fail(Status(ErrorCode::kIoError, std::string("sim render thread failed: ") + e.what()));
  }
}

SimBackend::SimBackend(std::string uri, SimOptions options)
    : Backend(uri), impl_(std::make_unique<Impl>()) {
  if (!options.camera) options.camera = DefaultSimCamera();
  impl_->options = std::move(options);
  impl_->uri = std::move(uri);
  impl_->R = impl_->options.R;
  impl_->t = impl_->options.t;
}

SimBackend::~SimBackend() { Close(); }

std::string SimBackend::model() const {
  return "synthetic catadioptric camera (" + std::string(impl_->options.camera->model_name()) + ")";
}

const SimOptions& SimBackend::options() const { return impl_->options; }

Status SimBackend::SetPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  if (Status s = CheckPose(impl_->options.scene, R, t); !s.ok()) return s;
  std::lock_guard lock(impl_->pose_mutex);
  impl_->R = R;
  impl_->t = t;
  return Status::Ok();
}

void SimBackend::GetPose(Eigen::Matrix3d* R, Eigen::Vector3d* t) const {
  std::lock_guard lock(impl_->pose_mutex);
  *R = impl_->R;
  *t = impl_->t;
}

bool SimBackend::FramePose(std::uint64_t sequence, Eigen::Matrix3d* R, Eigen::Vector3d* t) const {
  std::lock_guard lock(impl_->pose_mutex);
  const PoseRecord& record = impl_->history[sequence % kPoseHistory];
  if (record.sequence != sequence) return false;
  *R = record.R;
  *t = record.t;
  return true;
}

Status SimBackend::OpenDevice() {
  const SimOptions& o = impl_->options;
  if (o.width < 1 || o.width > kMaxSide || o.height < 1 || o.height > kMaxSide) {
    return Status(ErrorCode::kInvalidArgument,
                  "sim image size must be 1.." + std::to_string(kMaxSide) + " a side, got " +
                      std::to_string(o.width) + " x " + std::to_string(o.height));
  }
  if (!(o.noise_grey_levels >= 0.0 && o.noise_grey_levels <= kMaxNoise)) {
    return Status(ErrorCode::kInvalidArgument, "sim noise_grey_levels must be in [0, 50], got " +
                                                   std::to_string(o.noise_grey_levels));
  }
  if (!(o.frame_rate_hz >= 0.0 && o.frame_rate_hz <= kMaxFrameRateHz)) {
    return Status(ErrorCode::kInvalidArgument,
                  "sim frame_rate_hz must be in [0, 1000], got " + std::to_string(o.frame_rate_hz));
  }
  if (o.render_threads < 0 || o.render_threads > 64) {
    return Status(ErrorCode::kInvalidArgument,
                  "sim render_threads must be in [0, 64], got " + std::to_string(o.render_threads));
  }
  {
    std::lock_guard lock(impl_->pose_mutex);
    if (Status s = CheckPose(o.scene, impl_->R, impl_->t); !s.ok()) return s;
  }
  if (Status s = CheckSimTruth(o.truth, *o.camera, o.width, o.height); !s.ok()) return s;
  try {
    impl_->scene = std::make_shared<const Scene>(KindOf(o.scene), o.seed);
    SceneRendererOptions render_options;
    render_options.threads = o.render_threads;
    render_options.noise_grey_levels = o.noise_grey_levels;
    render_options.noise_seed = o.seed;
    if (o.truth.exact()) {
      impl_->renderer = std::make_unique<SceneRenderer>(o.camera, o.width, o.height, impl_->scene,
                                                        render_options);
    } else {
      impl_->noncentral =
          std::make_unique<NonCentralRenderer>(TrueBaseCamera(o.truth, *o.camera), o.truth, o.width,
                                               o.height, impl_->scene, render_options);
    }
  } catch (const std::exception& e) {
    impl_->renderer.reset();
    impl_->noncentral.reset();
    impl_->scene.reset();
    return Status(ErrorCode::kIoError, std::string("sim could not build its scene: ") + e.what());
  }
  return Status::Ok();
}

Negotiation SimBackend::ValidateConfig(const CaptureConfig& requested) const {
  const SimOptions& o = impl_->options;
  Negotiation n;
  n.config = requested;
  CaptureConfig& c = n.config;
  auto adjusted = [&](const std::string& note) {
    if (n.validity == ConfigValidity::kValid) n.validity = ConfigValidity::kAdjusted;
    n.notes.push_back(note);
  };
  // The camera model's K is made for one image size: sim renders that whole image, no ROI.
  const std::string size = std::to_string(o.width) + " x " + std::to_string(o.height);
  if (c.width == 0) c.width = o.width;
  if (c.height == 0) c.height = o.height;
  if (c.width != o.width || c.height != o.height) {
    adjusted("width x height " + std::to_string(c.width) + " x " + std::to_string(c.height) +
             " -> " + size + " (sim renders the whole image of its camera model)");
    c.width = o.width;
    c.height = o.height;
  }
  if (c.offset_x != 0 || c.offset_y != 0) {
    adjusted("offset " + std::to_string(c.offset_x) + ", " + std::to_string(c.offset_y) +
             " -> 0, 0 (sim has no region of interest)");
    c.offset_x = c.offset_y = 0;
  }
  if (c.pixel_format != PixelFormat::kMono8 && c.pixel_format != PixelFormat::kRGB8) {
    n.validity = ConfigValidity::kInvalid;
    n.notes.push_back("pixel_format " + std::string(PixelFormatName(c.pixel_format)) +
                      " is not offered by sim (Mono8, RGB8)");
  }
  const double max_rate = o.frame_rate_hz > 0.0 ? o.frame_rate_hz : kMaxFrameRateHz;
  if (c.frame_rate_hz == 0.0) {
    c.frame_rate_hz = o.frame_rate_hz;  // "as fast as the device goes": its own rate
  } else {
    c.frame_rate_hz = AdjustDouble("frame_rate_hz", c.frame_rate_hz, 0.0, max_rate, &n);
  }
  if (c.exposure_us) {
    c.exposure_us = AdjustDouble("exposure_us", *c.exposure_us, kMinExposureUs, kMaxExposureUs, &n);
  }
  if (c.gain_db) c.gain_db = AdjustDouble("gain_db", *c.gain_db, 0.0, kMaxGainDb, &n);
  return n;
}

Status SimBackend::ApplyConfig(const CaptureConfig& negotiated) {
  impl_->config = negotiated;
  return Status::Ok();
}

Status SimBackend::StartDevice() {
  Impl& m = *impl_;
  m.queue = std::make_unique<FrameQueue>(m.config.buffer_count);
  // The queue, one frame being rendered and one the reader holds; more are allocated on demand.
  m.buffers.SetCapacity(m.config.buffer_count + kSparePerPool);
  {
    std::lock_guard lock(m.control_mutex);
    m.stop = false;
    m.pending_triggers = 0;
  }
  m.skipped_slots = 0;
  {
    std::lock_guard lock(m.pose_mutex);
    m.history.fill(PoseRecord{});
  }
  try {
    m.thread = std::thread([&m] { m.RenderLoop(); });
  } catch (const std::exception& e) {
    return Status(ErrorCode::kIoError, std::string("sim could not start its thread: ") + e.what());
  }
  return Status::Ok();
}

Status SimBackend::StopDevice() {
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.control_mutex);
    m.stop = true;
  }
  m.control.notify_all();
  if (m.thread.joinable()) m.thread.join();
  return Status::Ok();
}

void SimBackend::CloseDevice() {
  impl_->renderer.reset();
  impl_->noncentral.reset();
  impl_->scene.reset();
}

Result<Frame> SimBackend::WaitDeviceFrame(int timeout_ms) { return impl_->queue->Pop(timeout_ms); }

Status SimBackend::SendTrigger() {
  {
    std::lock_guard lock(impl_->control_mutex);
    ++impl_->pending_triggers;
  }
  impl_->control.notify_all();
  return Status::Ok();
}

StreamStats SimBackend::DeviceStats() const {
  StreamStats stats;
  if (impl_->queue) stats.dropped = impl_->queue->dropped();
  stats.underruns = impl_->skipped_slots;
  return stats;
}

std::shared_ptr<const Camera> DefaultSimCamera() {
  static const std::shared_ptr<const Camera> camera = [] {
    Eigen::Matrix3d K;
    K << 1300.0, 0.0, 511.5, 0.0, 1300.0, 511.5, 0.0, 0.0, 1.0;
    return std::make_shared<const HyperbolicCamera>(28.1, 23.4, K, Eigen::Matrix3d::Identity(),
                                                    30.0);
  }();
  return camera;
}

Result<SimOptions> SimOptionsFromUri(const DeviceUri& uri) {
  if (uri.scheme != "sim") {
    return Status(ErrorCode::kInvalidArgument, "not a sim:// URI: '" + uri.text + "'");
  }
  if (!uri.target.empty()) {
    return Status(ErrorCode::kInvalidArgument,
                  "sim:// takes no target, got '" + uri.target + "' in '" + uri.text +
                      "' (parameters go after '?': sim://?scene=room&noise=2&seed=0&fps=30)");
  }
  SimOptions options;
  std::string unknown;
  bool distortion_given = false;
  RadTan camera_distortion{};
  for (const auto& [key, value] : uri.params) {
    if (key == "scene") {
      if (value == "room") {
        options.scene = SimOptions::Scene::kRoom;
      } else if (value == "corridor") {
        options.scene = SimOptions::Scene::kCorridor;
      } else {
        return Status(ErrorCode::kInvalidArgument,
                      "sim:// parameter scene=" + value + ": expected room or corridor");
      }
    } else if (key == "noise") {
      Result<double> v = ParseDouble(key, value, 0.0, kMaxNoise);
      if (!v.ok()) return v.status();
      options.noise_grey_levels = v.value();
    } else if (key == "fps") {
      Result<double> v = ParseDouble(key, value, 0.0, SimBackend::kMaxFrameRateHz);
      if (!v.ok()) return v.status();
      options.frame_rate_hz = v.value();
    } else if (key == "seed") {
      std::uint64_t seed = 0;
      const auto [end, error] = std::from_chars(value.data(), value.data() + value.size(), seed);
      if (error != std::errc() || end != value.data() + value.size() || value.empty()) {
        return Status(ErrorCode::kInvalidArgument,
                      "sim:// parameter seed=" + value + ": expected an integer in [0, 2^64)");
      }
      options.seed = seed;
    } else if (key == "offset_mm") {
      Result<Eigen::VectorXd> v = ParseNumberList(key, value, 3);
      if (!v.ok()) return v.status();
      options.truth.offset_mm = v.value();
    } else if (key == "tilt_deg") {
      Result<Eigen::VectorXd> v = ParseNumberList(key, value, 2);
      if (!v.ok()) return v.status();
      options.truth.tilt_rad = v.value() * (M_PI / 180.0);
    } else if (key == "distortion") {
      Result<Eigen::VectorXd> v = ParseNumberList(key, value, 4);
      if (!v.ok()) return v.status();
      distortion_given = true;
      for (int i = 0; i < 4; ++i) options.truth.distortion[i] = v.value()[i];
    } else if (key == "camera") {
      RadTan record_distortion{};
      Eigen::Vector2i size;
      Result<std::shared_ptr<const Camera>> camera =
          ReadCameraRecord(value, &record_distortion, &size);
      if (!camera.ok()) return camera.status();
      options.truth.camera = camera.value();
      options.truth.camera_file = value;
      camera_distortion = record_distortion;
      if (size.x() > 0) {
        options.width = size.x();
        options.height = size.y();
      }
    } else {
      unknown += (unknown.empty() ? "" : ", ") + key;
    }
  }
  if (!unknown.empty()) {
    return Status(ErrorCode::kInvalidArgument,
                  "unknown sim:// parameter(s): " + unknown +
                      " (known: scene, noise, seed, fps, offset_mm, tilt_deg, distortion, camera)");
  }
  // The record's lens is the true lens unless the URI names another; both is ambiguous.
  if (!IsZero(camera_distortion)) {
    if (distortion_given) {
      return Status(ErrorCode::kInvalidArgument,
                    "sim:// parameters distortion and camera=" + options.truth.camera_file +
                        " both give the lens's distortion; give one");
    }
    options.truth.distortion = camera_distortion;
  }
  return options;
}

Result<std::unique_ptr<Backend>> CreateSimBackend(const DeviceUri& uri) {
  Result<SimOptions> options = SimOptionsFromUri(uri);
  if (!options.ok()) return options.status();
  return std::unique_ptr<Backend>(new SimBackend(uri.text, std::move(options.value())));
}

std::vector<DeviceInfo> ListSimDevices() {
  return {{"sim://", "sim", "synthetic catadioptric camera"}};
}

}  // namespace omnipolar::capture
