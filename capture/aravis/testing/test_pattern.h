// The deterministic images the project's GigE Vision test camera sends, so that a client can
// check every pixel it receives by rendering the same frame itself.
//
// Sources of the grey image (full sensor, one per frame id):
//   kSimRoom      capture/sim's SceneRenderer: the paper's hyperbolic camera (DefaultSimCamera,
//                 its K rescaled to the sensor) in the sim room, turning about its mirror axis by
//                 one degree per frame, with 2 grey levels of sensor noise seeded by the frame id:
//                 rendered catadioptric frames (mirror rim, the camera's own reflection).
//   kPolarChecker a cheap stand-in without the geometry core: a dark border, the mirror's disc
//                 with a polar checkerboard that turns by one degree per frame, a dark disc in
//                 the middle.
// Both are the same bytes in every process on one machine (the sim renderer gives the same bytes
// at every SIMD level; its noise is a function of the seed and the frame id).
//
// Conventions: a pixel's value is a function of its sensor position (x + offset_x,
// y + offset_y) and the frame id, so a region of interest is a crop of the full frame. The
// first 8 bytes of every image are a stamp instead: the frame id, little-endian, so that a
// receiver can tell which frame it holds. Formats from the grey level v of a sensor pixel: Mono8
// v; Mono16 little-endian (v << 8 | (3x + y + id) & 0xFF); RGB8 (v, 255 - v, (3v + id) & 0xFF);
// BayerRG8 that RGB sampled on an RGGB mosaic whose phase follows the sensor position.
// Threading: Render is const and thread-safe (the sim renderer is used under a mutex).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "capture/frame.h"

namespace omnipolar::capture {
class SceneRenderer;
}

namespace omnipolar::capture::testing {

enum class PatternSource { kSimRoom, kPolarChecker };

class TestPattern {
 public:
  static constexpr std::size_t kStampBytes = 8;

  TestPattern(PatternSource source, int sensor_width, int sensor_height);
  ~TestPattern();

  // Writes the image of `frame_id` for the region (x0, y0, width, height) into `out`, which
  // holds width * height * BytesPerPixel(format) bytes (tight rows).
  void Render(std::uint64_t frame_id, int x0, int y0, int width, int height, PixelFormat format,
              std::uint8_t* out) const;
  std::vector<std::uint8_t> Render(std::uint64_t frame_id, int x0, int y0, int width, int height,
                                   PixelFormat format) const;

  static std::uint64_t ReadStamp(const std::uint8_t* image);
  PatternSource source() const { return source_; }
  int sensor_width() const { return sensor_width_; }
  int sensor_height() const { return sensor_height_; }

 private:
  // The grey image of the whole sensor for the frame.
  void RenderGrey(std::uint64_t frame_id, std::uint8_t* out) const;

  PatternSource source_;
  int sensor_width_;
  int sensor_height_;
  // kSimRoom: the renderer (one Render at a time).
  std::unique_ptr<SceneRenderer> renderer_;
  mutable std::mutex renderer_mutex_;
  // kPolarChecker, per sensor pixel: the angle in quarter degrees [0, 1440) and the ring index
  // inside the mirror disc (or outside / hole markers).
  std::vector<std::uint16_t> angle_;
  std::vector<std::uint8_t> ring_;
};

}  // namespace omnipolar::capture::testing
