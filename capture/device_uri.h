// Device names: scheme://target?key=value&key=value, e.g. sim://, aravis://127.0.0.1,
// v4l2:///dev/video0, libcamera://<id>, replay:///data/run1?loop=1.
#pragma once

#include <map>
#include <string>

#include "capture/status.h"

namespace omnipolar::capture {

struct DeviceUri {
  std::string scheme;
  std::string target;                         // what follows "://", before any '?'
  std::map<std::string, std::string> params;  // the query, decoded
  std::string text;                           // as given
};

Result<DeviceUri> ParseDeviceUri(const std::string& text);

}  // namespace omnipolar::capture
