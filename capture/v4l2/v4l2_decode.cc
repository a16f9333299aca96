#include "capture/v4l2/v4l2_decode.h"

#include <algorithm>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace omnipolar::capture {
namespace {

// BT.601 YCbCr -> R'G'B' in 16.16 fixed point. Limited range scales Y by 255/219 and chroma by
// 255/224; full range uses the JPEG (JFIF) equations.
struct YuvCoefficients {
  int y_offset;
  int y_scale;
  int r_v, g_u, g_v, b_u;
};

constexpr int kFixedOne = 1 << 16;
constexpr int Fixed(double x) { return static_cast<int>(x * kFixedOne + (x >= 0 ? 0.5 : -0.5)); }

constexpr YuvCoefficients kLimited601{
    16, Fixed(255.0 / 219.0), Fixed(1.596027), Fixed(0.391762), Fixed(0.812968), Fixed(2.017232)};
constexpr YuvCoefficients kFull601{
    0, kFixedOne, Fixed(1.402), Fixed(0.344136), Fixed(0.714136), Fixed(1.772)};

inline std::uint8_t Clamp8(int fixed_value) {
  const int v = (fixed_value + kFixedOne / 2) >> 16;
  return static_cast<std::uint8_t>(std::clamp(v, 0, 255));
}

inline void YuvToRgb(const YuvCoefficients& c, int y, int u, int v, std::uint8_t* rgb) {
  const int luma = (y - c.y_offset) * c.y_scale;
  u -= 128;
  v -= 128;
  rgb[0] = Clamp8(luma + c.r_v * v);
  rgb[1] = Clamp8(luma - c.g_u * u - c.g_v * v);
  rgb[2] = Clamp8(luma + c.b_u * u);
}

}  // namespace

Frame DecodeGrey(const std::uint8_t* src, std::size_t src_stride_bytes, int width, int height) {
  Frame frame = AllocateFrame(width, height, PixelFormat::kMono8);
  for (int row = 0; row < height; ++row) {
    std::memcpy(frame.data + row * frame.stride_bytes, src + row * src_stride_bytes,
                static_cast<std::size_t>(width));
  }
  return frame;
}

Frame DecodeYuyv(const std::uint8_t* src, std::size_t src_stride_bytes, int width, int height,
                 YuvRange range, PixelFormat out) {
  Frame frame = AllocateFrame(width, height, out);
  const YuvCoefficients& c = range == YuvRange::kFull ? kFull601 : kLimited601;
  for (int row = 0; row < height; ++row) {
    const std::uint8_t* s = src + row * src_stride_bytes;
    std::uint8_t* d = frame.data + row * frame.stride_bytes;
    if (out == PixelFormat::kMono8) {
      for (int x = 0; x < width; ++x) d[x] = s[2 * x];
      continue;
    }
    for (int x = 0; x < width; x += 2) {
      const std::uint8_t* pair = s + 2 * x;  // Y0 U Y1 V
      YuvToRgb(c, pair[0], pair[1], pair[3], d + 3 * x);
      if (x + 1 < width) YuvToRgb(c, pair[2], pair[1], pair[3], d + 3 * (x + 1));
    }
  }
  return frame;
}

Result<Frame> DecodeMjpeg(const std::uint8_t* data, std::size_t size_bytes, int width, int height,
                          PixelFormat out) {
  const cv::Mat encoded(1, static_cast<int>(size_bytes), CV_8UC1, const_cast<std::uint8_t*>(data));
  const bool grey = out == PixelFormat::kMono8;
  const int flags =
      (grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR) | cv::IMREAD_IGNORE_ORIENTATION;
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(encoded, flags);
  } catch (const cv::Exception& e) {
    return Status(ErrorCode::kIoError, std::string("MJPEG frame does not decode: ") + e.what());
  }
  if (decoded.empty()) {
    return Status(ErrorCode::kIoError,
                  "MJPEG frame does not decode (" + std::to_string(size_bytes) + " bytes)");
  }
  if (decoded.cols != width || decoded.rows != height) {
    return Status(ErrorCode::kIoError, "MJPEG frame decodes to " + std::to_string(decoded.cols) +
                                           "x" + std::to_string(decoded.rows) + ", expected " +
                                           std::to_string(width) + "x" + std::to_string(height));
  }
  Frame frame = AllocateFrame(width, height, out);
  cv::Mat target(height, width, grey ? CV_8UC1 : CV_8UC3, frame.data, frame.stride_bytes);
  if (grey) {
    decoded.copyTo(target);
  } else {
    cv::cvtColor(decoded, target, cv::COLOR_BGR2RGB);  // OpenCV decodes to B, G, R
  }
  return frame;
}

}  // namespace omnipolar::capture
