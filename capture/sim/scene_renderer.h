// Renders a Scene through a Camera of the geometry core (any model: hyperbolic, elliptic,
// parabolic, unified) into 8-bit grey images: the engine of sim://, independent of the backend.
//
// Model. Every pixel (u = column, v = row, origin at the centre of the top-left pixel) is one of
//   - housing:    Camera::Bearing fails there (outside the mirror rim, off the mirror): the dark
//                 camera housing, kHousingLevel;
//   - reflection: its bearing is within reflection_half_angle_rad of the bearing seen at the
//                 image of the mirror axis (pixel ~ K Rc e_z) — the camera's own image in its
//                 mirror, a dark disc of kReflectionLevel;
//   - scene:      its ray from the viewpoint F meets the room's box at one point, whose texture
//                 value (bilinear between texels) is the pixel's value. One ray a pixel, through
//                 the pixel's centre: no antialiasing (the texture is smooth at the scale of a
//                 pixel except on the sharp checkerboard and poster edges).
// The kinds and the rays (unit bearings in the camera frame F, float) are computed once, in the
// constructor; a frame then costs one rotation, one ray/box intersection and one texture lookup
// per scene pixel. Then brightness scales every value, Gaussian sensor noise is added (a table of
// 2^21 precomputed samples read from a per-frame offset: std noise_grey_levels, deterministic in
// (noise_seed, frame_index), the same in every pixel of every kind) and the result is rounded and
// clamped to 0..255.
//
// Pose: X_camera = R (X_world - t); t is the camera centre (the viewpoint F, mm) in the world, R
// a rotation (not checked here: the caller validates). A t outside the box is moved to the
// nearest point 1 mm inside it.
//
// Cost: the constructor takes about 0.1 s at 1024 x 1024 (a million Camera::Bearing calls, on
// the pool); a frame about 2.5 ms on one core of the 2-core development machine (AVX-512
// kernel), see bench/sim_render_bench.cc. The kernel is vectorised per instruction set
// (SimdLevel, geometry/simd_dispatch.h: baseline on every architecture, AVX2 and AVX-512 on x86)
// and gives the same bytes on each.
//
// Threading: the constructor starts threads - 1 worker threads; Render runs on them and on the
// caller, rows handed out in blocks. One Render at a time per renderer (it is not re-entrant);
// the accessors are safe from any thread. The output does not depend on the thread count.
//
// Failure modes: the constructor throws std::invalid_argument on a null camera or scene, a size
// outside 1..16384 or options out of range. Render has no failure mode.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "capture/sim/scene.h"
#include "capture/sim/worker_pool.h"
#include "geometry/camera.h"
#include "geometry/simd_dispatch.h"

namespace omnipolar::capture {

enum class PixelKind : std::uint8_t { kHousing, kReflection, kScene };

struct SceneRendererOptions {
  int threads = 2;  // in all, the caller's included; 0 = cores, <= 256
  // The pixel kernel's instruction set. Every choice gives the same bytes (the same IEEE
  // operations in another vector width). kAuto: the widest the CPU has within OMNIPOLAR_SIMD;
  // kNeon runs the baseline build (auto-vectorised with AdvSIMD); one the CPU lacks:
  // std::invalid_argument.
  SimdLevel simd = SimdLevel::kAuto;
  double reflection_half_angle_rad = 12.0 * M_PI / 180.0;  // 0: no reflection disc; < pi/2
  double noise_grey_levels = 0.0;                          // std of the sensor noise, 0..50
  std::uint64_t noise_seed = 0;
};

class SceneRenderer {
 public:
  static constexpr std::uint8_t kHousingLevel = 6;
  static constexpr std::uint8_t kReflectionLevel = 24;

  // Precomputes the kind and ray of every pixel of a width x height image (about 0.1 s at
  // 1024 x 1024 on two threads).
  SceneRenderer(std::shared_ptr<const Camera> camera, int width, int height,
                std::shared_ptr<const Scene> scene, SceneRendererOptions options = {});
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  // Renders one Mono8 image into out (height rows of width bytes, stride_bytes >= width apart).
  // brightness (clamped to [0, 1e4]) scales the scene, the reflection and the housing alike
  // (exposure, gain); frame_index chooses the noise.
  void Render(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::uint8_t* out,
              std::size_t stride_bytes, std::uint64_t frame_index, double brightness = 1.0);

  int width() const { return width_; }
  int height() const { return height_; }
  const Camera& camera() const { return *camera_; }
  const Scene& scene() const { return *scene_; }
  const SceneRendererOptions& options() const { return options_; }
  SimdLevel simd() const { return simd_; }  // the build in use (never kAuto)
  PixelKind kind(int col, int row) const {
    return kinds_[static_cast<std::size_t>(row) * width_ + col];
  }
  std::size_t scene_pixel_count() const { return ray_x_.size(); }
  // The bearing at the image of the mirror axis (the centre of the reflection disc), in F; zero
  // when the camera does not image its axis.
  const Eigen::Vector3d& axis_bearing() const { return axis_bearing_; }

 private:
  // A stretch of one row whose pixels are all of one kind; scene runs own rays
  // [first_ray, first_ray + col_end - col_begin).
  struct Run {
    int col_begin;
    int col_end;
    PixelKind kind;
    std::uint32_t first_ray;
  };
  struct Frame;   // the per-frame constants of the pixel kernel
  struct Kernel;  // the pixel kernel's passes, built for one SimdLevel

  void Precompute();
  void RenderRows(const Frame& frame, int row_begin, int row_end) const;

  std::shared_ptr<const Camera> camera_;
  int width_;
  int height_;
  std::shared_ptr<const Scene> scene_;
  SceneRendererOptions options_;
  WorkerPool pool_;
  SimdLevel simd_ = SimdLevel::kBaseline;
  const Kernel* kernel_ = nullptr;

  std::vector<PixelKind> kinds_;
  std::vector<Run> runs_;
  std::vector<std::uint32_t> row_runs_;  // runs of row r: [row_runs_[r], row_runs_[r + 1])
  std::vector<float> ray_x_, ray_y_, ray_z_;
  Eigen::Vector3d axis_bearing_ = Eigen::Vector3d::Zero();
  // The six faces' textures one after the other, so that the kernel gathers from one base.
  std::vector<std::uint8_t> atlas_;
  std::array<std::int32_t, kNumFaces> atlas_offset_{};
  std::vector<std::int8_t> noise_;  // kNoiseTableSize + width samples (a row never wraps)
};

}  // namespace omnipolar::capture
