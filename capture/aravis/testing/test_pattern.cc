#include "capture/aravis/testing/test_pattern.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"
#include "capture/sim/sim_backend.h"
#include "geometry/camera.h"

namespace omnipolar::capture::testing {
namespace {

constexpr std::uint8_t kOutside = 255;
constexpr std::uint8_t kHole = 254;
constexpr int kQuarterDegrees = 1440;
constexpr int kSectorQuarterDegrees = 60;  // 24 sectors
constexpr int kRings = 9;
constexpr double kSimNoiseGreyLevels = 2.0;
constexpr std::uint64_t kSimSeed = 7;

// DefaultSimCamera (the paper's hyperbolic mirror, 1024 x 1024) with K scaled to the sensor.
std::shared_ptr<const Camera> SimCamera(int width, int height) {
  if (width == 1024 && height == 1024) return DefaultSimCamera();
  const double scale = std::min(width, height) / 1024.0;
  Eigen::Matrix3d K;
  K << 1300.0 * scale, 0.0, 0.5 * (width - 1), 0.0, 1300.0 * scale, 0.5 * (height - 1), 0.0, 0.0,
      1.0;
  return std::make_shared<const HyperbolicCamera>(28.1, 23.4, K, Eigen::Matrix3d::Identity(), 30.0);
}

}  // namespace

TestPattern::TestPattern(PatternSource source, int sensor_width, int sensor_height)
    : source_(source), sensor_width_(sensor_width), sensor_height_(sensor_height) {
  if (source == PatternSource::kSimRoom) {
    SceneRendererOptions options;
    options.threads = 2;
    options.noise_grey_levels = kSimNoiseGreyLevels;
    options.noise_seed = kSimSeed;
    renderer_ = std::make_unique<SceneRenderer>(
        SimCamera(sensor_width, sensor_height), sensor_width, sensor_height,
        std::make_shared<const Scene>(SceneKind::kRoom, kSimSeed), options);
    return;
  }
  const std::size_t n = static_cast<std::size_t>(sensor_width) * sensor_height;
  angle_.resize(n);
  ring_.resize(n);
  const double cx = 0.5 * (sensor_width - 1), cy = 0.5 * (sensor_height - 1);
  const double rim = 0.46 * std::min(sensor_width, sensor_height);
  const double hole = 0.12 * std::min(sensor_width, sensor_height);
  for (int y = 0; y < sensor_height; ++y) {
    for (int x = 0; x < sensor_width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * sensor_width + x;
      const double dx = x - cx, dy = y - cy;
      const double r = std::sqrt(dx * dx + dy * dy);
      double a = std::atan2(dy, dx) * (kQuarterDegrees / (2.0 * M_PI));
      if (a < 0) a += kQuarterDegrees;
      angle_[i] = static_cast<std::uint16_t>(std::min(kQuarterDegrees - 1, static_cast<int>(a)));
      if (r >= rim) {
        ring_[i] = kOutside;
      } else if (r < hole) {
        ring_[i] = kHole;
      } else {
        // Rings widen towards the rim, as the elevation bands of a hyperbolic mirror do.
        const double t = (r - hole) / (rim - hole);
        ring_[i] =
            static_cast<std::uint8_t>(std::min(kRings - 1, static_cast<int>(t * t * kRings)));
      }
    }
  }
}

TestPattern::~TestPattern() = default;

void TestPattern::RenderGrey(std::uint64_t frame_id, std::uint8_t* out) const {
  if (renderer_) {
    const double angle = static_cast<double>(frame_id % 360) * M_PI / 180.0;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    std::lock_guard lock(renderer_mutex_);
    renderer_->Render(R, Eigen::Vector3d::Zero(), out, static_cast<std::size_t>(sensor_width_),
                      frame_id);
    return;
  }
  const std::size_t n = static_cast<std::size_t>(sensor_width_) * sensor_height_;
  for (std::size_t i = 0; i < n; ++i) {
    const int x = static_cast<int>(i % sensor_width_), y = static_cast<int>(i / sensor_width_);
    const std::uint8_t ring = ring_[i];
    if (ring == kOutside) {
      out[i] = static_cast<std::uint8_t>(10 + ((x ^ y) & 3));
    } else if (ring == kHole) {
      out[i] = static_cast<std::uint8_t>(40 + ((x + y) & 1) * 4);
    } else {
      const int angle = static_cast<int>((angle_[i] + frame_id * 4) % kQuarterDegrees);
      const int base = (((angle / kSectorQuarterDegrees) + ring) & 1) ? 190 : 55;
      const int texture = static_cast<int>((angle_[i] * 7u + ring * 13u + frame_id) & 31u);
      out[i] = static_cast<std::uint8_t>(base + texture);
    }
  }
}

void TestPattern::Render(std::uint64_t frame_id, int x0, int y0, int width, int height,
                         PixelFormat format, std::uint8_t* out) const {
  std::vector<std::uint8_t> grey(static_cast<std::size_t>(sensor_width_) * sensor_height_);
  RenderGrey(frame_id, grey.data());
  const int bpp = BytesPerPixel(format);
  for (int y = 0; y < height; ++y) {
    std::uint8_t* row = out + static_cast<std::size_t>(y) * width * bpp;
    const int sy = std::min(y0 + y, sensor_height_ - 1);
    for (int x = 0; x < width; ++x) {
      const int sx = std::min(x0 + x, sensor_width_ - 1);
      const std::uint8_t v = grey[static_cast<std::size_t>(sy) * sensor_width_ + sx];
      const auto blue = static_cast<std::uint8_t>((v * 3 + frame_id) & 0xFF);
      switch (format) {
        case PixelFormat::kMono8:
          row[x] = v;
          break;
        case PixelFormat::kMono16:
          row[2 * x] = static_cast<std::uint8_t>((sx * 3 + sy + frame_id) & 0xFF);
          row[2 * x + 1] = v;
          break;
        case PixelFormat::kRGB8:
          row[3 * x] = v;
          row[3 * x + 1] = static_cast<std::uint8_t>(255 - v);
          row[3 * x + 2] = blue;
          break;
        case PixelFormat::kBayerRG8: {
          const bool even_row = (sy & 1) == 0, even_col = (sx & 1) == 0;
          if (even_row && even_col) {
            row[x] = v;  // R
          } else if (!even_row && !even_col) {
            row[x] = blue;  // B
          } else {
            row[x] = static_cast<std::uint8_t>(255 - v);  // G
          }
          break;
        }
      }
    }
  }
  const std::size_t bytes = static_cast<std::size_t>(width) * height * bpp;
  std::uint8_t stamp[kStampBytes];
  for (std::size_t b = 0; b < kStampBytes; ++b) {
    stamp[b] = static_cast<std::uint8_t>(frame_id >> (8 * b));
  }
  std::memcpy(out, stamp, std::min(bytes, kStampBytes));
}

std::vector<std::uint8_t> TestPattern::Render(std::uint64_t frame_id, int x0, int y0, int width,
                                              int height, PixelFormat format) const {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(width) * height * BytesPerPixel(format));
  Render(frame_id, x0, y0, width, height, format, out.data());
  return out;
}

std::uint64_t TestPattern::ReadStamp(const std::uint8_t* image) {
  std::uint64_t id = 0;
  for (std::size_t b = 0; b < kStampBytes; ++b) {
    id |= static_cast<std::uint64_t>(image[b]) << (8 * b);
  }
  return id;
}

}  // namespace omnipolar::capture::testing
