#include "capture/v4l2/v4l2_listing.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <utility>
#include <vector>

#include "capture/v4l2/v4l2_backend.h"

namespace omnipolar::capture {
namespace {

// The capabilities of the node that was opened (device_caps when the driver fills them).
std::uint32_t NodeCaps(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

}  // namespace

std::string V4l2Text(const __u8* text, std::size_t size) {
  const char* s = reinterpret_cast<const char*>(text);
  return std::string(s, strnlen(s, size));
}

std::string V4l2CaptureProblem(const v4l2_capability& cap) {
  const std::uint32_t caps = NodeCaps(cap);
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) {
      return "is a multi-planar capture device, which the v4l2 backend does not support";
    }
    return "is not a video capture device (a metadata, output or codec node?)";
  }
  if (!(caps & V4L2_CAP_STREAMING)) return "has no streaming I/O (read() only)";
  return {};
}

std::vector<std::string> V4l2DeviceNodes() {
  std::vector<std::pair<long, std::string>> nodes;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= 5 || name.compare(0, 5, "video") != 0) continue;
    const std::string digits = name.substr(5);
    if (digits.size() > 9 ||
        !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    nodes.emplace_back(std::stol(digits), entry.path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  std::vector<std::string> paths;
  for (auto& [number, path] : nodes) paths.push_back(std::move(path));
  return paths;
}

std::vector<DeviceInfo> ListV4l2Devices(const std::vector<std::string>& paths,
                                        const V4l2Opener& opener) {
  std::vector<DeviceInfo> devices;
  for (const std::string& path : paths) {
    Result<std::unique_ptr<V4l2Device>> dev = opener(path);
    if (!dev.ok()) continue;
    v4l2_capability cap{};
    if (dev.value()->Ioctl(VIDIOC_QUERYCAP, &cap) != 0) continue;
    if (!V4l2CaptureProblem(cap).empty()) continue;
    devices.push_back({"v4l2://" + path, "v4l2",
                       V4l2Text(cap.card, sizeof cap.card) + " (" +
                           V4l2Text(cap.driver, sizeof cap.driver) + ")"});
  }
  return devices;
}

std::vector<DeviceInfo> ListV4l2Devices() {
  return ListV4l2Devices(V4l2DeviceNodes(), OpenSystemV4l2Device);
}

}  // namespace omnipolar::capture
