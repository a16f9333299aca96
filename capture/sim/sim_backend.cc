// PLACEHOLDER while the sim backend is written: compiles, does nothing useful.
#include "capture/sim/sim_backend.h"

namespace omnipolar::capture {

struct SimBackend::Impl {
  SimOptions options;
};

SimBackend::SimBackend(std::string uri, SimOptions options)
    : Backend(std::move(uri)), impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}
SimBackend::~SimBackend() = default;
std::string SimBackend::model() const { return "sim"; }
void SimBackend::SetPose(const Eigen::Matrix3d&, const Eigen::Vector3d&) {}
const SimOptions& SimBackend::options() const { return impl_->options; }
Status SimBackend::OpenDevice() { return Status(ErrorCode::kUnsupported, "placeholder"); }
Negotiation SimBackend::ValidateConfig(const CaptureConfig& r) const {
  Negotiation n;
  n.config = r;
  return n;
}
Status SimBackend::ApplyConfig(const CaptureConfig&) { return {}; }
Status SimBackend::StartDevice() { return {}; }
Status SimBackend::StopDevice() { return {}; }
void SimBackend::CloseDevice() {}
Result<Frame> SimBackend::WaitDeviceFrame(int) { return Status(ErrorCode::kUnsupported, "x"); }
Status SimBackend::SendTrigger() { return {}; }
StreamStats SimBackend::DeviceStats() const { return {}; }
Result<std::unique_ptr<Backend>> CreateSimBackend(const DeviceUri& uri) {
  return std::unique_ptr<Backend>(new SimBackend(uri.text, SimOptions{}));
}
Result<SimOptions> SimOptionsFromUri(const DeviceUri&) { return SimOptions{}; }
std::vector<DeviceInfo> ListSimDevices() { return {}; }

}  // namespace omnipolar::capture
