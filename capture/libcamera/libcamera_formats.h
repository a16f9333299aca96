// Pixel formats of the libcamera backend: which libcamera formats give each of our formats,
// and the conversion of a mapped buffer into a Frame.
//
// libcamera names its formats after DRM fourccs, whose names give the order of the components
// in a little-endian word, not in memory: RGB888 ('RG24') is B, G, R in memory and BGR888
// ('BG24') is R, G, B; XRGB8888 is B, G, R, X and XBGR8888 is R, G, B, X. Our RGB8 is R, G, B
// in memory, so BGR888 is the exact match and the other three are swapped or unpadded here.
//
// Delivered: Mono8 (from R8), RGB8 (from BGR888, RGB888, XBGR8888, XRGB8888), BayerRG8 (from
// SRGGB8). Mono16 has no 16-bit plain format in libcamera 0.0.3, and YUYV / MJPEG (what the
// UVC pipeline offers) are not decoded here: a UVC camera is better opened as v4l2:///dev/videoN.
//
// Threading: pure functions and constants.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "capture/frame.h"

namespace omnipolar::capture {

constexpr std::uint32_t DrmFourcc(char a, char b, char c, char d) {
  return static_cast<std::uint32_t>(a) | (static_cast<std::uint32_t>(b) << 8) |
         (static_cast<std::uint32_t>(c) << 16) | (static_cast<std::uint32_t>(d) << 24);
}

// The values of libcamera::formats::X.fourcc() (a test checks them against libcamera).
inline constexpr std::uint32_t kLibcameraR8 = DrmFourcc('R', '8', ' ', ' ');
inline constexpr std::uint32_t kLibcameraRGB888 = DrmFourcc('R', 'G', '2', '4');
inline constexpr std::uint32_t kLibcameraBGR888 = DrmFourcc('B', 'G', '2', '4');
inline constexpr std::uint32_t kLibcameraXRGB8888 = DrmFourcc('X', 'R', '2', '4');
inline constexpr std::uint32_t kLibcameraXBGR8888 = DrmFourcc('X', 'B', '2', '4');
inline constexpr std::uint32_t kLibcameraSRGGB8 = DrmFourcc('R', 'G', 'G', 'B');
inline constexpr std::uint32_t kLibcameraYUYV = DrmFourcc('Y', 'U', 'Y', 'V');
inline constexpr std::uint32_t kLibcameraMJPEG = DrmFourcc('M', 'J', 'P', 'G');

// The libcamera formats that give `out`, best first (empty: none).
std::vector<std::uint32_t> LibcameraFormatsFor(PixelFormat out);
// Bytes per pixel of one of those formats; 0 for any other.
int LibcameraBytesPerPixel(std::uint32_t fourcc);
// "BGR888" for the formats above, the four characters otherwise ("NV12"), "none" for 0.
std::string LibcameraFormatName(std::uint32_t fourcc);

// A frame of `out` from a buffer of `fourcc` (one of LibcameraFormatsFor(out)), rows
// `src_stride_bytes` apart. Tight rows in the frame.
Frame ConvertLibcameraBuffer(const std::uint8_t* src, std::size_t src_stride_bytes, int width,
                             int height, std::uint32_t fourcc, PixelFormat out);

}  // namespace omnipolar::capture
