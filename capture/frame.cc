#include "capture/frame.h"

#include <ctime>

namespace omnipolar::capture {

std::string_view PixelFormatName(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono8:
      return "Mono8";
    case PixelFormat::kMono16:
      return "Mono16";
    case PixelFormat::kRGB8:
      return "RGB8";
    case PixelFormat::kBayerRG8:
      return "BayerRG8";
  }
  return "Mono8";
}

std::optional<PixelFormat> ParsePixelFormat(std::string_view name) {
  for (PixelFormat f :
       {PixelFormat::kMono8, PixelFormat::kMono16, PixelFormat::kRGB8, PixelFormat::kBayerRG8}) {
    if (PixelFormatName(f) == name) return f;
  }
  return std::nullopt;
}

int BytesPerPixel(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono16:
      return 2;
    case PixelFormat::kRGB8:
      return 3;
    default:
      return 1;
  }
}

int Channels(PixelFormat format) { return format == PixelFormat::kRGB8 ? 3 : 1; }

std::int64_t MonotonicNowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Frame AllocateFrame(int width, int height, PixelFormat format) {
  Frame frame;
  frame.width = width;
  frame.height = height;
  frame.format = format;
  frame.stride_bytes = static_cast<std::size_t>(width) * BytesPerPixel(format);
  frame.buffer = std::make_shared<std::vector<std::uint8_t>>(frame.size_bytes());
  frame.data = frame.buffer->data();
  return frame;
}

}  // namespace omnipolar::capture
