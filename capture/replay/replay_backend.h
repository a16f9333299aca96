// replay://<folder>: plays back frames recorded by `omnipolar capture` (one lossless PNG and one
// JSON sidecar per frame), bit-exact, with their original timestamps, sequence numbers and
// metadata; or a plain folder of images (timestamps then made up at the requested rate).
//
// URI parameters: replay://<folder>?loop=0|1&realtime=0|1 (realtime: keep the recorded
// intervals between frames; default 0, as fast as they are read).
#pragma once

#include <memory>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"

namespace omnipolar::capture {

Result<std::unique_ptr<Backend>> CreateReplayBackend(const DeviceUri& uri);
std::vector<DeviceInfo> ListReplayDevices();

}  // namespace omnipolar::capture
