// sim://: a camera that renders a synthetic scene through any camera model of the geometry
// core, at a pose that can be changed while it streams. The default camera of the demo, the
// service and the tests.
//
// URI parameters: sim://?scene=room|corridor&noise=<grey levels>&seed=<n>&fps=<hz>
// (all optional). The pose is the camera's in the world: X_camera = R (X_world - t), so t is
// the camera's centre (mm) in the world frame, the convention of the rig's motions.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"
#include "geometry/camera.h"

namespace omnipolar::capture {

struct SimOptions {
  // The camera model; by default the paper's hyperbolic camera at 1024 x 1024.
  std::shared_ptr<const Camera> camera;
  int width = 1024;                   // image size in pixels
  int height = 1024;
  enum class Scene { kRoom, kCorridor } scene = Scene::kRoom;
  double noise_grey_levels = 2.0;     // standard deviation of the sensor noise (8-bit levels)
  std::uint64_t seed = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

class SimBackend : public Backend {
 public:
  SimBackend(std::string uri, SimOptions options);
  ~SimBackend() override;
  std::string backend_name() const override { return "sim"; }
  std::string model() const override;

  // Thread-safe; takes effect from the next rendered frame.
  void SetPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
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

Result<std::unique_ptr<Backend>> CreateSimBackend(const DeviceUri& uri);
// Parses the URI's parameters into options (camera left unset: the default).
Result<SimOptions> SimOptionsFromUri(const DeviceUri& uri);
std::vector<DeviceInfo> ListSimDevices();

}  // namespace omnipolar::capture
