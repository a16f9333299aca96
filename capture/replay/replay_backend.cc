// PLACEHOLDER while the replay backend is written.
#include "capture/replay/replay_backend.h"

namespace omnipolar::capture {

Result<std::unique_ptr<Backend>> CreateReplayBackend(const DeviceUri&) {
  return Status(ErrorCode::kUnsupported, "placeholder");
}
std::vector<DeviceInfo> ListReplayDevices() { return {}; }

}  // namespace omnipolar::capture
