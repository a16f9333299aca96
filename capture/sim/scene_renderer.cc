#include "capture/sim/scene_renderer.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace omnipolar::capture {
namespace {

constexpr int kMaxSide = 16384;
constexpr std::uint32_t kNoiseTableSize = 1u << 21;  // > 2 x 1024 x 1024: no repeat in a frame
constexpr std::uint32_t kNoiseMask = kNoiseTableSize - 1;
constexpr int kRowsPerBlock = 16;

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

std::uint8_t ToGrey(float value, int noise) {
  const int v = static_cast<int>(value + 0.5f) + noise;
  return static_cast<std::uint8_t>(v < 0 ? 0 : v > 255 ? 255 : v);
}

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("SceneRenderer: " + what);
}

// Checked before the pool starts its threads.
int CheckedThreads(int threads) {
  Require(threads >= 0 && threads <= 256,
          "threads must be in [0, 256], got " + std::to_string(threads));
  return threads;
}

constexpr double kMaxBrightness = 1e4;  // keeps 255 x brightness far inside int32

}  // namespace

// Per-frame constants of the pixel kernel, all in float (the kernel's precision: at 20 m a
// float resolves 1 um, far below a texel).
struct SceneRenderer::Frame {
  float m[9];          // R^T, row-major: world direction = R^T (camera direction)
  float to_max[3];     // max - o > 0 along each world axis (o: the camera centre)
  float to_min[3];     // o - min > 0
  float texel_o[3];    // texel coordinate of o along each world axis: o / texel - min / texel - 0.5
  float texel_max[3];  // the largest texel coordinate a bilinear lookup may start from, per axis
  int texels[3];       // texels along each world axis (a face's row length is that of its a axis)
  std::int32_t atlas_offset[kNumFaces];
  float inv_texel;
  float brightness;
  std::uint8_t housing;
  std::uint8_t reflection;
  std::uint32_t noise_offset;
  std::uint8_t* out;
  std::size_t stride;
};

namespace {

constexpr int kChunk = 64;  // pixels traced at once: the arrays below stay in L1

// A chunk of pixels in flight. Pass 1 (vectorised) traces the rays: where each meets the box,
// as the atlas index of the texel pair (i, j), (i + 1, j) and the pair one texture row up, and
// the bilinear weights. Pass 2 (scalar: a gather) loads the two pairs. Pass 3 (vectorised)
// interpolates, scales, adds the noise and stores.
struct Traced {
  std::int32_t top[kChunk];
  std::int32_t bottom[kChunk];
  float wa[kChunk];
  float wb[kChunk];
};

static_assert(std::endian::native == std::endian::little,
              "Gathered reads two texels as one little-endian 16-bit word");
struct Gathered {
  std::uint16_t top[kChunk];  // texel i in the low byte, i + 1 in the high byte
  std::uint16_t bottom[kChunk];
};

[[gnu::always_inline]] inline float Select(bool c, float a, float b) { return c ? a : b; }
[[gnu::always_inline]] inline std::int32_t Select(bool c, std::int32_t a, std::int32_t b) {
  return c ? a : b;
}
[[gnu::always_inline]] inline float Clamp(float x, float hi) {
  const float lo_clamped = x > 0.0f ? x : 0.0f;
  return lo_clamped < hi ? lo_clamped : hi;
}

template <typename FrameT>
[[gnu::always_inline]] inline void TraceBody(const FrameT& f, const float* __restrict rx,
                                             const float* __restrict ry, const float* __restrict rz,
                                             int n, Traced* __restrict out) {
  // Locals, not loads from f inside the selects: GCC if-converts selects between values but
  // not between loads, and a branch in the loop stops its vectorisation.
  const float m0 = f.m[0], m1 = f.m[1], m2 = f.m[2], m3 = f.m[3], m4 = f.m[4], m5 = f.m[5];
  const float m6 = f.m[6], m7 = f.m[7], m8 = f.m[8];
  const float hi_x = f.to_max[0], hi_y = f.to_max[1], hi_z = f.to_max[2];
  const float lo_x = f.to_min[0], lo_y = f.to_min[1], lo_z = f.to_min[2];
  const float o_x = f.texel_o[0], o_y = f.texel_o[1], o_z = f.texel_o[2];
  const float max_x = f.texel_max[0], max_y = f.texel_max[1], max_z = f.texel_max[2];
  const std::int32_t row_x = f.texels[0], row_y = f.texels[1];
  const std::int32_t base_x0 = f.atlas_offset[0], base_x1 = f.atlas_offset[1];
  const std::int32_t base_y0 = f.atlas_offset[2], base_y1 = f.atlas_offset[3];
  const std::int32_t base_z0 = f.atlas_offset[4], base_z1 = f.atlas_offset[5];
  const float inv_texel = f.inv_texel;
  for (int k = 0; k < n; ++k) {
    const float cx = rx[k], cy = ry[k], cz = rz[k];
    const float dx = m0 * cx + m1 * cy + m2 * cz;
    const float dy = m3 * cx + m4 * cy + m5 * cz;
    const float dz = m6 * cx + m7 * cy + m8 * cz;
    const float ax = std::fabs(dx), ay = std::fabs(dy), az = std::fabs(dz);
    // The ray leaves the box through the face whose distance n_k / |d_k| is least; comparing
    // n_i |d_j| with n_j |d_i| instead needs one division, and a zero component is never
    // chosen (n > 0 because the origin is strictly inside). Bitwise, not logical, operators:
    // no branches.
    const float nx = Select(dx >= 0.0f, hi_x, lo_x);
    const float ny = Select(dy >= 0.0f, hi_y, lo_y);
    const float nz = Select(dz >= 0.0f, hi_z, lo_z);
    const bool x_first = (nx * ay <= ny * ax) & (nx * az <= nz * ax);
    const bool y_first = !x_first & (ny * az <= nz * ay);
    const bool z_first = !x_first & !y_first;
    const float num = Select(x_first, nx, Select(y_first, ny, nz));
    const float den = Select(x_first, ax, Select(y_first, ay, az));
    const float s = num / den * inv_texel;
    // Texture axes: a = y on the x walls, x elsewhere; b = y on floor and ceiling, z elsewhere.
    const float ta =
        Clamp(Select(x_first, o_y + s * dy, o_x + s * dx), Select(x_first, max_y, max_x));
    const float tb =
        Clamp(Select(z_first, o_y + s * dy, o_z + s * dz), Select(z_first, max_y, max_z));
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

template <typename FrameT>
void TraceBaseline(const FrameT& f, const float* rx, const float* ry, const float* rz, int n,
                   Traced* out) {
  TraceBody(f, rx, ry, rz, n, out);
}

[[gnu::always_inline]] inline void ShadeBody(const Traced& __restrict traced,
                                             const Gathered& __restrict gathered,
                                             const std::int8_t* __restrict noise, float brightness,
                                             int n, std::uint8_t* __restrict out) {
  for (int k = 0; k < n; ++k) {
    const float t0 = static_cast<float>(gathered.top[k] & 0xff);
    const float t1 = static_cast<float>(gathered.top[k] >> 8);
    const float b0 = static_cast<float>(gathered.bottom[k] & 0xff);
    const float b1 = static_cast<float>(gathered.bottom[k] >> 8);
    const float top = t0 + traced.wa[k] * (t1 - t0);
    const float bottom = b0 + traced.wa[k] * (b1 - b0);
    // Values are >= 0, so truncating v + 0.5 rounds to nearest, as ToGrey does.
    const std::int32_t v =
        static_cast<std::int32_t>((top + traced.wb[k] * (bottom - top)) * brightness + 0.5f) +
        noise[k];
    out[k] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
  }
}

void ShadeBaseline(const Traced& traced, const Gathered& gathered, const std::int8_t* noise,
                   float brightness, int n, std::uint8_t* out) {
  ShadeBody(traced, gathered, noise, brightness, n, out);
}

// The same loops built for AVX2 and AVX-512, chosen per renderer (SimdLevel). All builds do the
// same IEEE operations in other vector widths — no FMA, -ffp-contract=off — so the images are
// identical on every path. The trace loop vectorises only with -fno-trapping-math. Both flags
// are set for this file in CMakeLists.txt. On aarch64 the baseline build is the AdvSIMD one:
// GCC vectorises both loops 4 floats wide there, which is what NEON intrinsics would do; the
// gather between them is scalar on every architecture (neither SSE2 nor NEON has a gather).
#if OMNIPOLAR_SIMD_X86
template <typename FrameT>
[[gnu::target("avx2")]] void TraceAvx2(const FrameT& f, const float* rx, const float* ry,
                                       const float* rz, int n, Traced* out) {
  TraceBody(f, rx, ry, rz, n, out);
}

template <typename FrameT>
[[gnu::target("avx512f,avx512vl,avx512bw,avx512dq,prefer-vector-width=512")]] void TraceAvx512(
    const FrameT& f, const float* rx, const float* ry, const float* rz, int n, Traced* out) {
  TraceBody(f, rx, ry, rz, n, out);
}

[[gnu::target("avx2")]] void ShadeAvx2(const Traced& traced, const Gathered& gathered,
                                       const std::int8_t* noise, float brightness, int n,
                                       std::uint8_t* out) {
  ShadeBody(traced, gathered, noise, brightness, n, out);
}

[[gnu::target("avx512f,avx512vl,avx512bw,avx512dq,prefer-vector-width=512")]] void ShadeAvx512(
    const Traced& traced, const Gathered& gathered, const std::int8_t* noise, float brightness,
    int n, std::uint8_t* out) {
  ShadeBody(traced, gathered, noise, brightness, n, out);
}
#endif

}  // namespace

struct SceneRenderer::Kernel {
  void (*trace)(const Frame&, const float*, const float*, const float*, int, Traced*);
  void (*shade)(const Traced&, const Gathered&, const std::int8_t*, float, int, std::uint8_t*);
};

SceneRenderer::SceneRenderer(std::shared_ptr<const Camera> camera, int width, int height,
                             std::shared_ptr<const Scene> scene, SceneRendererOptions options)
    : camera_(std::move(camera)),
      width_(width),
      height_(height),
      scene_(std::move(scene)),
      options_(options),
      pool_(CheckedThreads(options.threads)) {
  Require(camera_ != nullptr, "camera is null");
  Require(scene_ != nullptr, "scene is null");
  Require(width >= 1 && width <= kMaxSide && height >= 1 && height <= kMaxSide,
          "image size must be 1.." + std::to_string(kMaxSide) + " pixels a side, got " +
              std::to_string(width) + " x " + std::to_string(height));
  Require(options.reflection_half_angle_rad >= 0.0 && options.reflection_half_angle_rad < M_PI / 2,
          "reflection_half_angle_rad must be in [0, pi/2)");
  Require(options.noise_grey_levels >= 0.0 && options.noise_grey_levels <= 50.0,
          "noise_grey_levels must be in [0, 50]");
  static const Kernel kBaselineKernel{TraceBaseline<Frame>, ShadeBaseline};
  kernel_ = &kBaselineKernel;
#if OMNIPOLAR_SIMD_X86
  static const Kernel kAvx2Kernel{TraceAvx2<Frame>, ShadeAvx2};
  static const Kernel kAvx512Kernel{TraceAvx512<Frame>, ShadeAvx512};
  // Throws std::invalid_argument for a level the CPU lacks, or a bad OMNIPOLAR_SIMD.
  simd_ =
      ChooseSimdLevel({SimdLevel::kBaseline, SimdLevel::kAvx2, SimdLevel::kAvx512}, options.simd);
  if (simd_ == SimdLevel::kAvx2) kernel_ = &kAvx2Kernel;
  if (simd_ == SimdLevel::kAvx512) kernel_ = &kAvx512Kernel;
#else
  simd_ = ChooseSimdLevel({SimdLevel::kBaseline}, options.simd);
#endif

  for (int f = 0; f < kNumFaces; ++f) {
    const FaceTexture& t = scene_->texture(static_cast<Face>(f));
    atlas_offset_[f] = static_cast<std::int32_t>(atlas_.size());
    atlas_.insert(atlas_.end(), t.texels.begin(), t.texels.end());
  }
  atlas_.push_back(0);  // a 16-bit load of the last texel pair stays inside

  // Gaussian samples by Box-Muller from our own hash, so that the noise is the same on every
  // platform; int8 is enough for std <= 50 (the rare tails beyond 2.5 std at 50 are clipped).
  noise_.resize(kNoiseTableSize + width_);
  for (std::uint32_t k = 0; k < kNoiseTableSize; k += 2) {
    const std::uint64_t h = Mix(options_.noise_seed * 0x2545f4914f6cdd1dULL + k);
    const double r = std::sqrt(-2.0 * std::log(1.0 - Unit(h)));
    const double phi = 2.0 * M_PI * Unit(Mix(h));
    const double s = options_.noise_grey_levels;
    noise_[k] =
        static_cast<std::int8_t>(std::clamp(std::lround(s * r * std::cos(phi)), -127L, 127L));
    noise_[k + 1] =
        static_cast<std::int8_t>(std::clamp(std::lround(s * r * std::sin(phi)), -127L, 127L));
  }
  std::copy_n(noise_.begin(), width_, noise_.begin() + kNoiseTableSize);

  Precompute();
}

SceneRenderer::~SceneRenderer() = default;

void SceneRenderer::Precompute() {
  // The disc of the camera's reflection is centred on the ray seen at the image of the mirror
  // axis: every model here images the axis direction e_z at u ~ K Rc e_z.
  const Eigen::Vector3d axis_h = camera_->K() * camera_->Rc() * Eigen::Vector3d::UnitZ();
  Eigen::Vector3d axis_bearing;
  if (camera_->Bearing(axis_h.head<2>() / axis_h.z(), &axis_bearing)) axis_bearing_ = axis_bearing;
  const double cos_disc = std::cos(options_.reflection_half_angle_rad);
  const bool has_disc =
      options_.reflection_half_angle_rad > 0.0 && axis_bearing_.squaredNorm() > 0.0;

  // The bearings of all pixels, in parallel (a million Camera::Bearing calls), then one serial
  // pass to gather them into runs.
  const std::size_t pixels = static_cast<std::size_t>(width_) * height_;
  kinds_.assign(pixels, PixelKind::kHousing);
  std::vector<float> dense(3 * pixels, 0.0f);
  pool_.ParallelFor(height_, kRowsPerBlock, [&](int row_begin, int row_end) {
    for (int v = row_begin; v < row_end; ++v) {
      for (int u = 0; u < width_; ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * width_ + u;
        Eigen::Vector3d d;
        if (!camera_->Bearing(Eigen::Vector2d(u, v), &d) || !d.allFinite()) continue;
        if (has_disc && d.dot(axis_bearing_) > cos_disc) {
          kinds_[k] = PixelKind::kReflection;
          continue;
        }
        kinds_[k] = PixelKind::kScene;
        for (int c = 0; c < 3; ++c) dense[3 * k + c] = static_cast<float>(d[c]);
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
      runs_.push_back({u, end, row[u], static_cast<std::uint32_t>(ray_x_.size())});
      if (row[u] == PixelKind::kScene) {
        for (int c = u; c < end; ++c) {
          const float* d = &dense[3 * (static_cast<std::size_t>(v) * width_ + c)];
          ray_x_.push_back(d[0]);
          ray_y_.push_back(d[1]);
          ray_z_.push_back(d[2]);
        }
      }
      u = end;
    }
  }
  row_runs_[height_] = static_cast<std::uint32_t>(runs_.size());
}

void SceneRenderer::Render(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::uint8_t* out,
                           std::size_t stride_bytes, std::uint64_t frame_index, double brightness) {
  Frame frame;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) frame.m[3 * r + c] = static_cast<float>(R(c, r));
  }
  const Eigen::Vector3d& lo = scene_->min_mm();
  const Eigen::Vector3d& hi = scene_->max_mm();
  frame.inv_texel = static_cast<float>(1.0 / Scene::kTexelMm);
  for (int k = 0; k < 3; ++k) {
    // Strictly inside, so that no ray starts on a face (0 / 0 in the kernel).
    const double o =
        std::clamp(std::isfinite(t[k]) ? t[k] : 0.5 * (lo[k] + hi[k]), lo[k] + 1.0, hi[k] - 1.0);
    frame.to_max[k] = static_cast<float>(hi[k] - o);
    frame.to_min[k] = static_cast<float>(o - lo[k]);
    frame.texel_o[k] = static_cast<float>((o - lo[k]) / Scene::kTexelMm - 0.5);
    frame.texels[k] = static_cast<int>(std::lround((hi[k] - lo[k]) / Scene::kTexelMm));
    frame.texel_max[k] = static_cast<float>(frame.texels[k]) - 1.001f;
  }
  std::copy(atlas_offset_.begin(), atlas_offset_.end(), frame.atlas_offset);
  frame.brightness = static_cast<float>(
      std::clamp(std::isfinite(brightness) ? brightness : 1.0, 0.0, kMaxBrightness));
  frame.housing = ToGrey(kHousingLevel * frame.brightness, 0);
  frame.reflection = ToGrey(kReflectionLevel * frame.brightness, 0);
  frame.noise_offset =
      static_cast<std::uint32_t>(Mix(Mix(options_.noise_seed) ^ frame_index)) & kNoiseMask;
  frame.out = out;
  frame.stride = stride_bytes;
  pool_.ParallelFor(height_, kRowsPerBlock,
                    [&](int row_begin, int row_end) { RenderRows(frame, row_begin, row_end); });
}

void SceneRenderer::RenderRows(const Frame& f, int row_begin, int row_end) const {
  const auto trace = kernel_->trace;
  const auto shade = kernel_->shade;
  // With no noise the table is all zeros: one code path either way.
  Traced traced;
  Gathered gathered;
  const std::uint8_t* atlas = atlas_.data();
  for (int v = row_begin; v < row_end; ++v) {
    std::uint8_t* out = f.out + static_cast<std::size_t>(v) * f.stride;
    // The same sample for pixel (u, v) whichever thread renders it.
    const std::int8_t* noise = &noise_[(f.noise_offset + static_cast<std::uint32_t>(v) *
                                                             static_cast<std::uint32_t>(width_)) &
                                       kNoiseMask];
    for (std::uint32_t r = row_runs_[v]; r < row_runs_[v + 1]; ++r) {
      const Run& run = runs_[r];
      if (run.kind != PixelKind::kScene) {
        const std::uint8_t level = run.kind == PixelKind::kHousing ? f.housing : f.reflection;
        for (int u = run.col_begin; u < run.col_end; ++u) out[u] = ToGrey(level, noise[u]);
        continue;
      }
      for (int u0 = run.col_begin; u0 < run.col_end; u0 += kChunk) {
        const int n = std::min(kChunk, run.col_end - u0);
        const std::size_t ray = run.first_ray + static_cast<std::size_t>(u0 - run.col_begin);
        trace(f, &ray_x_[ray], &ray_y_[ray], &ray_z_[ray], n, &traced);
        for (int k = 0; k < n; ++k) {
          std::memcpy(&gathered.top[k], atlas + traced.top[k], 2);
          std::memcpy(&gathered.bottom[k], atlas + traced.bottom[k], 2);
        }
        shade(traced, gathered, noise + u0, f.brightness, n, out + u0);
      }
    }
  }
}

}  // namespace omnipolar::capture
