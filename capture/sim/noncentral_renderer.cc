#include "capture/sim/noncentral_renderer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace omnipolar::capture {
namespace {

constexpr int kMaxSide = 16384;
constexpr int kRowsPerBlock = 16;
constexpr double kMaxBrightness = 1e4;

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("NonCentralRenderer: " + what);
}

int CheckedThreads(int threads) {
  Require(threads >= 0 && threads <= 256,
          "threads must be in [0, 256], got " + std::to_string(threads));
  return threads;
}

double CheckedNoise(double std_grey_levels) {
  Require(std_grey_levels >= 0.0 && std_grey_levels <= 50.0,
          "noise_grey_levels must be in [0, 50], got " + std::to_string(std_grey_levels));
  return std_grey_levels;
}

std::uint8_t ToGrey(float value, int noise) {
  const int v = static_cast<int>(value + 0.5f) + noise;
  return static_cast<std::uint8_t>(v < 0 ? 0 : v > 255 ? 255 : v);
}

}  // namespace

// Per-frame constants, in float like the central kernel (at 20 m a float resolves 1 um).
struct NonCentralRenderer::Frame {
  float m[9];  // R^T, row-major: world = R^T (F) + t
  float t[3];
  float lo[3], hi[3];
  const std::uint8_t* texels[kNumFaces];
  int width[kNumFaces], height[kNumFaces];
  float min_a[kNumFaces], min_b[kNumFaces];
  float inv_texel;
  float brightness;
  std::uint8_t housing, reflection;
  std::uint64_t frame_index;
  std::uint8_t* out;
  std::size_t stride;
};

NonCentralRenderer::NonCentralRenderer(const Camera& camera, const SimTruth& truth, int width,
                                       int height, std::shared_ptr<const Scene> scene,
                                       const SceneRendererOptions& options)
    : optics_(camera, truth),
      width_(width),
      height_(height),
      scene_(std::move(scene)),
      pool_(CheckedThreads(options.threads)),
      noise_(CheckedNoise(options.noise_grey_levels), options.noise_seed,
             std::clamp(width, 1, kMaxSide)) {
  Require(scene_ != nullptr, "scene is null");
  Require(width >= 1 && width <= kMaxSide && height >= 1 && height <= kMaxSide,
          "image size must be 1.." + std::to_string(kMaxSide) + " pixels a side, got " +
              std::to_string(width) + " x " + std::to_string(height));
  Precompute();
}

void NonCentralRenderer::Precompute() {
  const std::size_t pixels = static_cast<std::size_t>(width_) * height_;
  kinds_.assign(pixels, PixelKind::kHousing);
  std::vector<float> dense(6 * pixels, 0.0f);
  pool_.ParallelFor(height_, kRowsPerBlock, [&](int row_begin, int row_end) {
    for (int v = row_begin; v < row_end; ++v) {
      for (int u = 0; u < width_; ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * width_ + u;
        Eigen::Vector3d origin, direction;
        const RayKind kind = optics_.CastPixel(Eigen::Vector2d(u, v), &origin, &direction);
        if (kind == RayKind::kHousing) continue;
        if (kind == RayKind::kReflection) {
          kinds_[k] = PixelKind::kReflection;
          continue;
        }
        kinds_[k] = PixelKind::kScene;
        for (int c = 0; c < 3; ++c) {
          dense[6 * k + c] = static_cast<float>(origin[c]);
          dense[6 * k + 3 + c] = static_cast<float>(direction[c]);
        }
      }
    }
  });
  row_runs_.assign(height_ + 1, 0);
  for (int v = 0; v < height_; ++v) {
    row_runs_[v] = static_cast<std::uint32_t>(runs_.size());
    const PixelKind* row = &kinds_[static_cast<std::size_t>(v) * width_];
    for (int u = 0; u < width_;) {
      int end = u + 1;
      while (end < width_ && row[end] == row[u]) ++end;
      runs_.push_back({u, end, row[u], static_cast<std::uint32_t>(origin_x_.size())});
      if (row[u] == PixelKind::kScene) {
        for (int c = u; c < end; ++c) {
          const float* p = &dense[6 * (static_cast<std::size_t>(v) * width_ + c)];
          origin_x_.push_back(p[0]);
          origin_y_.push_back(p[1]);
          origin_z_.push_back(p[2]);
          dir_x_.push_back(p[3]);
          dir_y_.push_back(p[4]);
          dir_z_.push_back(p[5]);
        }
      }
      u = end;
    }
  }
  row_runs_[height_] = static_cast<std::uint32_t>(runs_.size());
}

void NonCentralRenderer::Render(const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                std::uint8_t* out, std::size_t stride_bytes,
                                std::uint64_t frame_index, double brightness) {
  Frame f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f.m[3 * r + c] = static_cast<float>(R(c, r));
  }
  const Eigen::Vector3d& lo = scene_->min_mm();
  const Eigen::Vector3d& hi = scene_->max_mm();
  for (int k = 0; k < 3; ++k) {
    // The mirror points lie within a few cm of t: keep them strictly inside the box.
    const double o = std::clamp(std::isfinite(t[k]) ? t[k] : 0.5 * (lo[k] + hi[k]),
                                lo[k] + kWallMarginMm, hi[k] - kWallMarginMm);
    f.t[k] = static_cast<float>(o);
    f.lo[k] = static_cast<float>(lo[k]);
    f.hi[k] = static_cast<float>(hi[k]);
  }
  for (int face = 0; face < kNumFaces; ++face) {
    const FaceTexture& texture = scene_->texture(static_cast<Face>(face));
    f.texels[face] = texture.texels.data();
    f.width[face] = texture.width;
    f.height[face] = texture.height;
    f.min_a[face] = static_cast<float>(texture.min_ab_mm.x());
    f.min_b[face] = static_cast<float>(texture.min_ab_mm.y());
  }
  f.inv_texel = static_cast<float>(1.0 / Scene::kTexelMm);
  f.brightness = static_cast<float>(
      std::clamp(std::isfinite(brightness) ? brightness : 1.0, 0.0, kMaxBrightness));
  f.housing = ToGrey(SceneRenderer::kHousingLevel * f.brightness, 0);
  f.reflection = ToGrey(SceneRenderer::kReflectionLevel * f.brightness, 0);
  f.frame_index = frame_index;
  f.out = out;
  f.stride = stride_bytes;
  pool_.ParallelFor(height_, kRowsPerBlock,
                    [&](int row_begin, int row_end) { RenderRows(f, row_begin, row_end); });
}

void NonCentralRenderer::RenderRows(const Frame& f, int row_begin, int row_end) const {
  for (int v = row_begin; v < row_end; ++v) {
    std::uint8_t* out = f.out + static_cast<std::size_t>(v) * f.stride;
    const std::int8_t* noise = noise_.Row(f.frame_index, v);
    for (std::uint32_t r = row_runs_[v]; r < row_runs_[v + 1]; ++r) {
      const Run& run = runs_[r];
      if (run.kind != PixelKind::kScene) {
        const std::uint8_t level = run.kind == PixelKind::kHousing ? f.housing : f.reflection;
        for (int u = run.col_begin; u < run.col_end; ++u) out[u] = ToGrey(level, noise[u]);
        continue;
      }
      for (int u = run.col_begin; u < run.col_end; ++u) {
        const std::size_t k = run.first_ray + static_cast<std::size_t>(u - run.col_begin);
        const float mx = origin_x_[k], my = origin_y_[k], mz = origin_z_[k];
        const float cx = dir_x_[k], cy = dir_y_[k], cz = dir_z_[k];
        const float o[3] = {f.m[0] * mx + f.m[1] * my + f.m[2] * mz + f.t[0],
                            f.m[3] * mx + f.m[4] * my + f.m[5] * mz + f.t[1],
                            f.m[6] * mx + f.m[7] * my + f.m[8] * mz + f.t[2]};
        const float d[3] = {f.m[0] * cx + f.m[1] * cy + f.m[2] * cz,
                            f.m[3] * cx + f.m[4] * cy + f.m[5] * cz,
                            f.m[6] * cx + f.m[7] * cy + f.m[8] * cz};
        // The face the ray leaves the box through: the least distance to a plane ahead.
        int axis = 0;
        float s = INFINITY;
        for (int a = 0; a < 3; ++a) {
          if (d[a] == 0.0f) continue;
          const float along = ((d[a] > 0.0f ? f.hi[a] : f.lo[a]) - o[a]) / d[a];
          if (along < s) {
            s = along;
            axis = a;
          }
        }
        const int face = 2 * axis + (d[axis] > 0.0f ? 1 : 0);
        // Texture axes: a = y on the x walls, x elsewhere; b = y on floor and ceiling, z else.
        const int axis_a = axis == 0 ? 1 : 0, axis_b = axis == 2 ? 1 : 2;
        const int w = f.width[face], h = f.height[face];
        const float ta = std::clamp(
            (o[axis_a] + s * d[axis_a] - f.min_a[face]) * f.inv_texel - 0.5f, 0.0f, w - 1.0f);
        const float tb = std::clamp(
            (o[axis_b] + s * d[axis_b] - f.min_b[face]) * f.inv_texel - 0.5f, 0.0f, h - 1.0f);
        const int i = std::min(static_cast<int>(ta), w - 2);
        const int j = std::min(static_cast<int>(tb), h - 2);
        const float wa = ta - i, wb = tb - j;
        const std::uint8_t* p = f.texels[face] + static_cast<std::size_t>(j) * w + i;
        const float top = p[0] + wa * (p[1] - p[0]);
        const float bottom = p[w] + wa * (p[w + 1] - p[w]);
        out[u] = ToGrey((top + wb * (bottom - top)) * f.brightness, noise[u]);
      }
    }
  }
}

}  // namespace omnipolar::capture
