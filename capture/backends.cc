#include "capture/backends.h"

#include "capture/replay/replay_backend.h"
#include "capture/sim/sim_backend.h"
#if OMNIPOLAR_WITH_ARAVIS
#include "capture/aravis/aravis_backend.h"
#endif
#if OMNIPOLAR_WITH_V4L2
#include "capture/v4l2/v4l2_backend.h"
#endif
#if OMNIPOLAR_WITH_LIBCAMERA
#include "capture/libcamera/libcamera_backend.h"
#endif

namespace omnipolar::capture {

const std::vector<BackendEntry>& CompiledBackends() {
  static const std::vector<BackendEntry> entries = {
    {"sim", "renders a synthetic scene through a geometry camera model", CreateSimBackend,
     ListSimDevices},
    {"replay", "plays back a folder of frames recorded by omnipolar capture", CreateReplayBackend,
     ListReplayDevices},
#if OMNIPOLAR_WITH_ARAVIS
    {"aravis", "GigE Vision / USB3 Vision cameras through Aravis 0.8", CreateAravisBackend,
     ListAravisDevices},
#endif
#if OMNIPOLAR_WITH_V4L2
    {"v4l2", "USB (UVC) cameras through Video4Linux2", CreateV4l2Backend, ListV4l2Devices},
#endif
#if OMNIPOLAR_WITH_LIBCAMERA
    {"libcamera", "cameras through libcamera", CreateLibcameraBackend, ListLibcameraDevices},
#endif
  };
  return entries;
}

Result<std::unique_ptr<Backend>> CreateBackend(const std::string& text) {
  Result<DeviceUri> uri = ParseDeviceUri(text);
  if (!uri.ok()) return uri.status();
  std::string known;
  for (const BackendEntry& entry : CompiledBackends()) {
    if (entry.scheme == uri->scheme) return entry.create(uri.value());
    known += (known.empty() ? "" : ", ") + std::string(entry.scheme) + "://";
  }
  return Status(ErrorCode::kInvalidArgument,
                "no backend for '" + uri->scheme + "://' in this build; compiled: " + known);
}

std::vector<DeviceInfo> ListDevices() {
  std::vector<DeviceInfo> all;
  for (const BackendEntry& entry : CompiledBackends()) {
    for (DeviceInfo& info : entry.list()) all.push_back(std::move(info));
  }
  return all;
}

}  // namespace omnipolar::capture
