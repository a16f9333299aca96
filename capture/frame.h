// A captured frame: pixels in a shared buffer (so Python can view them without a copy) and the
// metadata every backend fills.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace omnipolar::capture {

// Pixel formats as delivered to users. Devices may send others (YUYV, MJPEG); the backend
// decodes those to RGB8 or Mono8 and says so in the negotiated configuration.
enum class PixelFormat { kMono8, kMono16, kRGB8, kBayerRG8 };

std::string_view PixelFormatName(PixelFormat format);  // "Mono8", "Mono16", "RGB8", "BayerRG8"
std::optional<PixelFormat> ParsePixelFormat(std::string_view name);
int BytesPerPixel(PixelFormat format);
int Channels(PixelFormat format);

struct Frame {
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kMono8;
  std::size_t stride_bytes = 0;   // bytes from one row to the next
  std::int64_t timestamp_ns = 0;  // CLOCK_MONOTONIC, when the device stamped the frame
                                  // (the start or end of readout, as the driver does)
  std::uint64_t sequence = 0;     // per stream, from 0; gaps mean dropped frames
  std::string device_id;
  bool complete = true;      // false: lost data; such frames are never "good"
  double exposure_us = 0.0;  // as applied for this frame, 0 when unknown
  double gain_db = 0.0;
  // Owner of the pixels; `data` points into it. Shared so that a numpy view can keep it alive.
  std::shared_ptr<std::vector<std::uint8_t>> buffer;
  std::uint8_t* data = nullptr;

  std::size_t size_bytes() const { return stride_bytes * static_cast<std::size_t>(height); }
};

// Now on CLOCK_MONOTONIC, the clock of every frame timestamp.
std::int64_t MonotonicNowNs();

// A frame whose pixels live in a new buffer of width x height x bpp bytes (tight rows).
Frame AllocateFrame(int width, int height, PixelFormat format);

}  // namespace omnipolar::capture
