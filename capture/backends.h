// The compiled backends, listed explicitly (a self-registering global in a static library is
// dropped by the linker), and the one entry point that opens a device by URI.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "capture/backend.h"
#include "capture/device_uri.h"

namespace omnipolar::capture {

struct DeviceInfo {
  std::string uri;      // what to pass to CreateBackend
  std::string backend;  // scheme
  std::string model;
};

struct BackendEntry {
  std::string_view scheme;
  std::string_view description;
  Result<std::unique_ptr<Backend>> (*create)(const DeviceUri& uri);
  std::vector<DeviceInfo> (*list)();  // the devices this backend sees now
};

const std::vector<BackendEntry>& CompiledBackends();

// A closed backend for the URI; Open() it next. kInvalidArgument for an unknown scheme (the
// message lists the compiled ones) or a malformed URI.
Result<std::unique_ptr<Backend>> CreateBackend(const std::string& uri);

std::vector<DeviceInfo> ListDevices();

}  // namespace omnipolar::capture
