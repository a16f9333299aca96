// sim://: a camera that renders a synthetic scene through any camera model of the geometry
// core, at a pose that can be changed while it streams. The default camera of the demo, the
// service and the tests.
//
// URI parameters: sim://?scene=room|corridor&noise=<grey levels>&seed=<n>&fps=<hz>, and the
// true camera when it differs from the believed one (sim_truth.h): offset_mm=dx,dy,dz,
// tilt_deg=ax,ay, distortion=k1,k2,p1,p2, camera=FILE (a camera record). All optional; any
// other parameter, a bad value, or a target after "sim://", is kInvalidArgument naming it. The pose
// is the camera's in the world: X_camera = R (X_world - t), so t is the camera's centre (mm) in
// the world frame, the convention of the rig's motions. The world (capture/sim/scene.h) has z up
// and its origin 1.2 m above the floor; the default pose (R = I, t = 0) stands the camera there
// with its mirror axis vertical.
//
// The device: 1024 x 1024 by default (the size the camera model's K is made for; other sizes
// are adjusted to it), Mono8 or RGB8 (grey replicated in the three channels), free-run (paced at
// frame_rate_hz, or as fast as it renders when 0) or software trigger (one frame per Trigger()).
// Exposure and gain scale the brightness: exposure_us / 10 ms x 10^(gain_db / 20), defaults
// 10 ms and 0 dB, both reported in every frame. Rendering runs on a thread of the backend (and
// the renderer's helpers), frames reach WaitFrame through a FrameQueue of buffer_count frames
// that drops the oldest when the reader falls behind (counted in stats().dropped).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"
#include "capture/sim/sim_truth.h"
#include "geometry/camera.h"

namespace omnipolar::capture {

struct SimOptions {
  // The camera model; by default the paper's hyperbolic camera at 1024 x 1024.
  std::shared_ptr<const Camera> camera;
  int width = 1024;  // image size in pixels
  int height = 1024;
  enum class Scene { kRoom, kCorridor } scene = Scene::kRoom;
  double noise_grey_levels = 2.0;  // standard deviation of the sensor noise (8-bit levels)
  std::uint64_t seed = 0;          // the world's texture and the noise
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  // The device's own frame rate: what a request for 0 ("as fast as the device goes") gets and the
  // highest it accepts. 0: unpaced, as fast as it renders. 60 Hz, like a lab camera, so that an
  // idle live view does not keep both cores busy; sim://?fps=0 lifts it.
  double frame_rate_hz = 60.0;
  int render_threads = 2;  // threads rendering one frame; 0 = one per core
  // The true camera: by default `camera` itself (rendered on the central path); otherwise its
  // frames are rendered non-centrally (noncentral_renderer.h). Checked in Open().
  SimTruth truth;
};

class SimBackend : public Backend {
 public:
  // Exposure and gain limits, and the exposure at which brightness is 1.
  static constexpr double kReferenceExposureUs = 10000.0;
  static constexpr double kMinExposureUs = 10.0;
  static constexpr double kMaxExposureUs = 1e6;
  static constexpr double kMaxGainDb = 24.0;
  static constexpr double kMaxFrameRateHz = 1000.0;

  // A null options.camera is replaced by DefaultSimCamera(). Options are checked in Open().
  SimBackend(std::string uri, SimOptions options);
  ~SimBackend() override;
  std::string backend_name() const override { return "sim"; }
  std::string model() const override;

  // Thread-safe; takes effect from the next rendered frame, in any state (before Open too).
  // kInvalidArgument, and the pose unchanged, unless R is a rotation (to 1e-6) and t is finite
  // and inside the scene's box.
  Status SetPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
  // The pose the next frame will be rendered at. Thread-safe.
  void GetPose(Eigen::Matrix3d* R, Eigen::Vector3d* t) const;
  // The pose a frame of the current (or last) stream was rendered at, for the last 256 frames;
  // false for an older or unknown sequence number. Thread-safe.
  bool FramePose(std::uint64_t sequence, Eigen::Matrix3d* R, Eigen::Vector3d* t) const;
  // As constructed (options().R and t are the initial pose; GetPose has the current one).
  const SimOptions& options() const;

 protected:
  Status OpenDevice() override;
  Negotiation ValidateConfig(const CaptureConfig& requested) const override;
  Status ApplyConfig(const CaptureConfig& negotiated) override;
  Status StartDevice() override;
  Status StopDevice() override;
  void CloseDevice() override;
  Result<Frame> WaitDeviceFrame(int timeout_ms) override;
  Status SendTrigger() override;
  StreamStats DeviceStats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The paper's camera: HyperbolicCamera(a = 28.1, b = 23.4, K = [1300 0 511.5; 0 1300 511.5;
// 0 0 1], Rc = I, rim_radius = 30 mm), made for 1024 x 1024 images. One shared instance.
std::shared_ptr<const Camera> DefaultSimCamera();

Result<std::unique_ptr<Backend>> CreateSimBackend(const DeviceUri& uri);
// Parses the URI's parameters into options (camera left unset: the default).
Result<SimOptions> SimOptionsFromUri(const DeviceUri& uri);
std::vector<DeviceInfo> ListSimDevices();

}  // namespace omnipolar::capture
