// Renders the Scene through the sim's true camera (sim_truth.h) when it is not the believed one:
// every pixel's ray is cast from the true lens centre, reflected off the mirror (mirror_optics.h)
// and traced from its mirror point against the room. The rim and the camera's own reflection
// (the dark disc) therefore move with the misplacement as they would on a bench. Used only when
// the truth is not exact; the exact default keeps the central SceneRenderer.
//
// Pixel kinds, levels, brightness and noise are the central renderer's (scene_renderer.h): the
// housing kHousingLevel, the reflection kReflectionLevel, the scene its bilinear texel; the
// noise is the same construction (sensor_noise.h). One ray a pixel, through its centre.
//
// Cost: the constructor casts every pixel once (about 0.2 s at 1024 x 1024 on two threads);
// a frame then costs, per scene pixel, one rotation of its origin and direction, one ray/box
// intersection and one bilinear lookup, in portable float code written so that the compiler
// vectorises it for the target it builds for (no intrinsics, no per-ISA builds): see
// bench/sim_render_bench.cc for the figure beside the central path's.
//
// Pose: X_camera = R (X_world - t), the mirror frame F being the camera's frame. The mirror
// points sit a few centimetres from F, so t is kept at least kWallMarginMm inside the box.
//
// Threading: as SceneRenderer (one Render at a time; the pool's threads share each frame).
// Failure: the constructor throws std::invalid_argument for a camera MirrorOptics refuses, a
// null scene, a size outside 1..16384 or options out of range.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "capture/sim/mirror_optics.h"
#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"
#include "capture/sim/sensor_noise.h"
#include "capture/sim/worker_pool.h"

namespace omnipolar::capture {

class NonCentralRenderer {
 public:
  static constexpr double kWallMarginMm = 100.0;

  // `camera`: the true base camera (TrueBaseCamera); `truth` its misplacement and lens. Only
  // threads, noise_grey_levels and noise_seed of `options` are read.
  NonCentralRenderer(const Camera& camera, const SimTruth& truth, int width, int height,
                     std::shared_ptr<const Scene> scene, const SceneRendererOptions& options);

  // As SceneRenderer::Render.
  void Render(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::uint8_t* out,
              std::size_t stride_bytes, std::uint64_t frame_index, double brightness = 1.0);

  int width() const { return width_; }
  int height() const { return height_; }
  PixelKind kind(int col, int row) const {
    return kinds_[static_cast<std::size_t>(row) * width_ + col];
  }
  std::size_t scene_pixel_count() const { return origin_x_.size(); }
  const MirrorOptics& optics() const { return optics_; }

 private:
  struct Run {
    int col_begin;
    int col_end;
    PixelKind kind;
    std::uint32_t first_ray;
  };
  struct Frame;
  struct Traced;

  void Precompute();
  void RenderRows(const Frame& frame, int row_begin, int row_end) const;

  MirrorOptics optics_;
  int width_;
  int height_;
  std::shared_ptr<const Scene> scene_;
  WorkerPool pool_;
  SensorNoise noise_;

  std::vector<PixelKind> kinds_;
  std::vector<Run> runs_;
  std::vector<std::uint32_t> row_runs_;
  // Per scene pixel, in the mirror frame F (float: mm near F and unit directions).
  std::vector<float> origin_x_, origin_y_, origin_z_;
  std::vector<float> dir_x_, dir_y_, dir_z_;
  // The six faces' textures one after the other (one gather base), and where each starts.
  std::vector<std::uint8_t> atlas_;
  std::array<std::int32_t, kNumFaces> atlas_offset_{};
};

}  // namespace omnipolar::capture
