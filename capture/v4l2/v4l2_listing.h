// Which Video4Linux2 nodes the v4l2 backend can stream from, and the listing of them
// (ListV4l2Devices and V4l2DeviceNodes, declared in v4l2_backend.h, are defined beside these).
#pragma once

#include <linux/videodev2.h>

#include <cstddef>
#include <string>

namespace omnipolar::capture {

// Why a node is not a device the backend can stream from (a single-planar capture device with
// streaming I/O); empty when it is.
std::string V4l2CaptureProblem(const v4l2_capability& cap);
// A fixed-size, NUL-padded driver string (v4l2_capability's card, driver) as text.
std::string V4l2Text(const __u8* text, std::size_t size);

}  // namespace omnipolar::capture
