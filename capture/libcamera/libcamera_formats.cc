#include "capture/libcamera/libcamera_formats.h"

#include <cstring>
#include <utility>

namespace omnipolar::capture {

std::vector<std::uint32_t> LibcameraFormatsFor(PixelFormat out) {
  switch (out) {
    case PixelFormat::kMono8:
      return {kLibcameraR8};
    case PixelFormat::kRGB8:
      return {kLibcameraBGR888, kLibcameraRGB888, kLibcameraXBGR8888, kLibcameraXRGB8888};
    case PixelFormat::kBayerRG8:
      return {kLibcameraSRGGB8};
    case PixelFormat::kMono16:
      break;
  }
  return {};
}

int LibcameraBytesPerPixel(std::uint32_t fourcc) {
  switch (fourcc) {
    case kLibcameraR8:
    case kLibcameraSRGGB8:
      return 1;
    case kLibcameraRGB888:
    case kLibcameraBGR888:
      return 3;
    case kLibcameraXRGB8888:
    case kLibcameraXBGR8888:
      return 4;
    default:
      return 0;
  }
}

std::string LibcameraFormatName(std::uint32_t fourcc) {
  switch (fourcc) {
    case 0:
      return "none";
    case kLibcameraR8:
      return "R8";
    case kLibcameraRGB888:
      return "RGB888";
    case kLibcameraBGR888:
      return "BGR888";
    case kLibcameraXRGB8888:
      return "XRGB8888";
    case kLibcameraXBGR8888:
      return "XBGR8888";
    case kLibcameraSRGGB8:
      return "SRGGB8";
    case kLibcameraYUYV:
      return "YUYV";
    case kLibcameraMJPEG:
      return "MJPEG";
    default:
      break;
  }
  std::string name(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) name[i] = c;
  }
  while (!name.empty() && name.back() == ' ') name.pop_back();
  return name;
}

Frame ConvertLibcameraBuffer(const std::uint8_t* src, std::size_t src_stride_bytes, int width,
                             int height, std::uint32_t fourcc, PixelFormat out) {
  Frame frame = AllocateFrame(width, height, out);
  const int in_bpp = LibcameraBytesPerPixel(fourcc);
  // Where R, G and B sit in a source pixel.
  int r = 0, g = 1, b = 2;
  if (fourcc == kLibcameraRGB888 || fourcc == kLibcameraXRGB8888) std::swap(r, b);
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride_bytes;
    std::uint8_t* d = frame.data + y * frame.stride_bytes;
    if (in_bpp == BytesPerPixel(out) && r == 0) {
      std::memcpy(d, s, frame.stride_bytes);  // R8, SRGGB8, BGR888: the same bytes
      continue;
    }
    for (int x = 0; x < width; ++x, s += in_bpp, d += 3) {
      d[0] = s[r];
      d[1] = s[g];
      d[2] = s[b];
    }
  }
  return frame;
}

}  // namespace omnipolar::capture
