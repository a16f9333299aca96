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
  int texels[3];       // texels along each world axis (a face's row length is its a axis')
  float texel_max[3];  // the largest texel coordinate a bilinear lookup may start from
  std::int32_t atlas_offset[kNumFaces];
  float inv_texel;
  float brightness;
  std::uint8_t housing, reflection;
  std::uint64_t frame_index;
  std::uint8_t* out;
  std::size_t stride;
};

namespace {

constexpr int kChunk = 64;  // pixels traced at once: the arrays stay in L1

inline float Select(bool c, float a, float b) { return c ? a : b; }
inline std::int32_t Select(bool c, std::int32_t a, std::int32_t b) { return c ? a : b; }
inline float Clamp(float x, float hi) {
  const float lo_clamped = x > 0.0f ? x : 0.0f;
  return lo_clamped < hi ? lo_clamped : hi;
}

}  // namespace

// A chunk of rays traced: the atlas index of each bilinear lookup's texel pairs and weights.
struct NonCentralRenderer::Traced {
  std::int32_t top[kChunk];
  std::int32_t bottom[kChunk];
  float wa[kChunk];
  float wb[kChunk];
};

namespace {

// One chunk of rays against the box: branch-free selects so that the loop vectorises (with
// -fno-trapping-math, set for this file). Each ray has its own origin (its mirror point), so
// unlike the central kernel the distances to the faces are per ray.
template <typename FrameT, typename TracedT>
void TraceChunk(const FrameT& f, const float* __restrict mx, const float* __restrict my,
                const float* __restrict mz, const float* __restrict cx, const float* __restrict cy,
                const float* __restrict cz, int n, TracedT* __restrict out) {
  const float m0 = f.m[0], m1 = f.m[1], m2 = f.m[2], m3 = f.m[3], m4 = f.m[4], m5 = f.m[5];
  const float m6 = f.m[6], m7 = f.m[7], m8 = f.m[8];
  const float tx = f.t[0], ty = f.t[1], tz = f.t[2];
  const float lo_x = f.lo[0], lo_y = f.lo[1], lo_z = f.lo[2];
  const float hi_x = f.hi[0], hi_y = f.hi[1], hi_z = f.hi[2];
  const float max_x = f.texel_max[0], max_y = f.texel_max[1], max_z = f.texel_max[2];
  const std::int32_t row_x = f.texels[0], row_y = f.texels[1];
  const std::int32_t base_x0 = f.atlas_offset[0], base_x1 = f.atlas_offset[1];
  const std::int32_t base_y0 = f.atlas_offset[2], base_y1 = f.atlas_offset[3];
  const std::int32_t base_z0 = f.atlas_offset[4], base_z1 = f.atlas_offset[5];
  const float inv_texel = f.inv_texel;
  for (int k = 0; k < n; ++k) {
    const float ox = m0 * mx[k] + m1 * my[k] + m2 * mz[k] + tx;
    const float oy = m3 * mx[k] + m4 * my[k] + m5 * mz[k] + ty;
    const float oz = m6 * mx[k] + m7 * my[k] + m8 * mz[k] + tz;
    const float dx = m0 * cx[k] + m1 * cy[k] + m2 * cz[k];
    const float dy = m3 * cx[k] + m4 * cy[k] + m5 * cz[k];
    const float dz = m6 * cx[k] + m7 * cy[k] + m8 * cz[k];
    const float ax = std::fabs(dx), ay = std::fabs(dy), az = std::fabs(dz);
    // The face whose distance n_k / |d_k| is least, compared as n_i |d_j| <= n_j |d_i| (one
    // division; n > 0 since the origin is strictly inside).
    const float nx = Select(dx >= 0.0f, hi_x - ox, ox - lo_x);
    const float ny = Select(dy >= 0.0f, hi_y - oy, oy - lo_y);
    const float nz = Select(dz >= 0.0f, hi_z - oz, oz - lo_z);
    const bool x_first = (nx * ay <= ny * ax) & (nx * az <= nz * ax);
    const bool y_first = !x_first & (ny * az <= nz * ay);
    const bool z_first = !x_first & !y_first;
    const float num = Select(x_first, nx, Select(y_first, ny, nz));
    const float den = Select(x_first, ax, Select(y_first, ay, az));
    const float s = num / den;
    // Texel coordinates along each axis of the hit point; a = y on the x walls, x elsewhere;
    // b = y on floor and ceiling, z elsewhere.
    const float px = (ox + s * dx - lo_x) * inv_texel - 0.5f;
    const float py = (oy + s * dy - lo_y) * inv_texel - 0.5f;
    const float pz = (oz + s * dz - lo_z) * inv_texel - 0.5f;
    const float ta = Clamp(Select(x_first, py, px), Select(x_first, max_y, max_x));
    const float tb = Clamp(Select(z_first, py, pz), Select(z_first, max_y, max_z));
    const std::int32_t ia = static_cast<std::int32_t>(ta);
    const std::int32_t ib = static_cast<std::int32_t>(tb);
    out->wa[k] = ta - static_cast<float>(ia);
    out->wb[k] = tb - static_cast<float>(ib);
    const std::int32_t row = Select(x_first, row_y, row_x);
    const std::int32_t base = Select(x_first, Select(dx >= 0.0f, base_x1, base_x0),
                                     Select(y_first, Select(dy >= 0.0f, base_y1, base_y0),
                                            Select(dz >= 0.0f, base_z1, base_z0)));
    out->top[k] = base + ib * row + ia;
    out->bottom[k] = base + (ib + 1) * row + ia;
  }
}

}  // namespace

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
  for (int f = 0; f < kNumFaces; ++f) {
    const FaceTexture& texture = scene_->texture(static_cast<Face>(f));
    atlas_offset_[f] = static_cast<std::int32_t>(atlas_.size());
    atlas_.insert(atlas_.end(), texture.texels.begin(), texture.texels.end());
  }
  atlas_.push_back(0);  // a lookup of the last texel pair stays inside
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
    f.texels[k] = static_cast<int>(std::lround((hi[k] - lo[k]) / Scene::kTexelMm));
    f.texel_max[k] = static_cast<float>(f.texels[k]) - 1.001f;
  }
  std::copy(atlas_offset_.begin(), atlas_offset_.end(), f.atlas_offset);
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
  Traced traced;
  const std::uint8_t* atlas = atlas_.data();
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
      for (int u0 = run.col_begin; u0 < run.col_end; u0 += kChunk) {
        const int n = std::min(kChunk, run.col_end - u0);
        const std::size_t k = run.first_ray + static_cast<std::size_t>(u0 - run.col_begin);
        TraceChunk(f, &origin_x_[k], &origin_y_[k], &origin_z_[k], &dir_x_[k], &dir_y_[k],
                   &dir_z_[k], n, &traced);
        for (int i = 0; i < n; ++i) {
          const std::uint8_t* top = atlas + traced.top[i];
          const std::uint8_t* bottom = atlas + traced.bottom[i];
          const float t = top[0] + traced.wa[i] * (top[1] - top[0]);
          const float b = bottom[0] + traced.wa[i] * (bottom[1] - bottom[0]);
          out[u0 + i] = ToGrey((t + traced.wb[i] * (b - t)) * f.brightness, noise[u0 + i]);
        }
      }
    }
  }
}

}  // namespace omnipolar::capture
