// Pixel decoding for the v4l2 backend: the device formats it reads (GREY, YUYV, MJPEG) into the
// formats users get (Mono8, RGB8), always into a new Frame with tight rows.
//
// Conventions: `src_stride_bytes` is the driver's bytesperline (rows may be padded); RGB8 is
// R, G, B in memory. YUYV (Y0 U Y1 V per pixel pair) is BT.601, limited range (Y 16..235,
// Cb/Cr 16..240) unless the driver reports V4L2_QUANTIZATION_FULL_RANGE; YUYV -> Mono8 is the
// luma byte as sent (no range expansion, like OpenCV's COLOR_YUV2GRAY_YUYV). MJPEG is decoded
// by OpenCV (libjpeg-turbo, which supplies the standard Huffman tables that UVC cameras omit),
// ignoring any EXIF orientation.
//
// Threading: pure functions. Failure modes: DecodeMjpeg returns kIoError for data that does
// not decode or decodes to another size; the others cannot fail (the caller checks sizes).
#pragma once

#include <cstddef>
#include <cstdint>

#include "capture/frame.h"
#include "capture/status.h"

namespace omnipolar::capture {

enum class YuvRange { kLimited, kFull };

// GREY (or any 1-byte format) -> Mono8.
Frame DecodeGrey(const std::uint8_t* src, std::size_t src_stride_bytes, int width, int height);

// YUYV -> RGB8 or Mono8 (`out` must be one of them). An odd width uses the last pair's chroma.
Frame DecodeYuyv(const std::uint8_t* src, std::size_t src_stride_bytes, int width, int height,
                 YuvRange range, PixelFormat out);

// One JPEG image of `size_bytes` -> RGB8 or Mono8 of width x height.
Result<Frame> DecodeMjpeg(const std::uint8_t* data, std::size_t size_bytes, int width, int height,
                          PixelFormat out);

}  // namespace omnipolar::capture
