// Frames/s of the sim:// renderer (capture/sim/scene_renderer.h) at 1024 x 1024 Mono8 on 2
// threads and on 1, beside a peer measured in the same run: OpenCV's cv::remap (INTER_LINEAR)
// of a 1024 x 1024 8-bit texture through precomputed maps — the same "one lookup per pixel"
// work done by a mature, SIMD-optimised library — with float maps (CV_32FC1) and with the
// fixed-point maps of cv::convertMaps (CV_16SC2, remap's fastest path).
//
// What each does per frame: ours rotates every pixel's ray by the pose, intersects it with the
// room's box, gathers a bilinear texel from that face and adds sensor noise (the pose changes
// every frame); remap reads its maps and gathers a bilinear texel (its maps are fixed: a new
// pose would need new maps). The remap maps send the scene pixels of our camera to an
// equirectangular texture of their bearings and the rest outside the texture (constant border).
//
// Ours runs with the widest kernel build the CPU has (SimdLevel, geometry/simd_dispatch.h) and,
// beside it, with every narrower build down to the portable baseline, so that the cost of the
// portable path shows.
//
// Repeats of ours and the peer are interleaved so that load from other processes on this
// shared machine hits both alike; best and median over the repeats are printed.
//
//   sim_render_bench [--repeats N] [--seconds S]     (defaults: 7 repeats of 0.5 s each)
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "capture/sim/noncentral_renderer.h"
#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"
#include "capture/sim/sim_backend.h"

namespace {

using omnipolar::capture::DefaultSimCamera;
using omnipolar::capture::PixelKind;
using omnipolar::capture::Scene;
using omnipolar::capture::SceneKind;
using omnipolar::capture::SceneRenderer;
using omnipolar::capture::SceneRendererOptions;
using Clock = std::chrono::steady_clock;

constexpr int kSide = 1024;

// Frames/s of `frame` called repeatedly for at least `seconds` (after one warm-up call).
double FramesPerSecond(const std::function<void(int)>& frame, double seconds) {
  frame(0);
  int frames = 0;
  const Clock::time_point start = Clock::now();
  double elapsed = 0.0;
  do {
    frame(++frames);
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < seconds);
  return frames / elapsed;
}

struct Series {
  std::string name;
  int threads;
  std::function<void(int)> frame;
  std::vector<double> fps;
};

}  // namespace

int main(int argc, char** argv) {
  int repeats = 7;
  double seconds = 0.5;
  for (int k = 1; k < argc; ++k) {
    if (!std::strcmp(argv[k], "--repeats") && k + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++k]));
    } else if (!std::strcmp(argv[k], "--seconds") && k + 1 < argc) {
      seconds = std::max(0.05, std::atof(argv[++k]));
    } else {
      std::fprintf(stderr, "usage: %s [--repeats N] [--seconds S]\n", argv[0]);
      return 2;
    }
  }

  const auto build_start = Clock::now();
  auto scene = std::make_shared<const Scene>(SceneKind::kRoom, 0);
  const auto scene_done = Clock::now();
  SceneRendererOptions options;
  options.noise_grey_levels = 2.0;
  options.threads = 2;
  SceneRenderer ours2(DefaultSimCamera(), kSide, kSide, scene, options);
  const auto renderer_done = Clock::now();
  options.threads = 1;
  SceneRenderer ours1(DefaultSimCamera(), kSide, kSide, scene, options);
  // The non-central path (a true camera misplaced from the believed one, sim_truth.h): per-pixel
  // ray origins on the mirror, portable code.
  omnipolar::capture::SimTruth misplaced;
  misplaced.offset_mm = Eigen::Vector3d(0.8, -0.6, 1.5);
  misplaced.tilt_rad = Eigen::Vector2d(0.5, -0.3) * (M_PI / 180.0);
  const auto noncentral_start = Clock::now();
  options.threads = 2;
  omnipolar::capture::NonCentralRenderer noncentral2(*DefaultSimCamera(), misplaced, kSide, kSide,
                                                     scene, options);
  const auto noncentral_done = Clock::now();
  options.threads = 1;
  omnipolar::capture::NonCentralRenderer noncentral1(*DefaultSimCamera(), misplaced, kSide, kSide,
                                                     scene, options);
  // The narrower builds (the portable baseline first), on 2 threads and on 1.
  std::vector<std::unique_ptr<SceneRenderer>> narrower;
  for (omnipolar::SimdLevel level : omnipolar::SupportedSimdLevels()) {
    if (level == ours2.simd() || level == omnipolar::SimdLevel::kNeon) continue;
    options.simd = level;
    for (int threads : {2, 1}) {
      options.threads = threads;
      narrower.push_back(
          std::make_unique<SceneRenderer>(DefaultSimCamera(), kSide, kSide, scene, options));
    }
  }

  // The peer's input: an 8-bit texture (blurred noise, like ours) and maps from the same
  // camera's bearings, azimuth to columns and elevation to rows.
  cv::Mat texture(kSide, kSide, CV_8UC1);
  cv::randu(texture, 0, 256);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.5);
  cv::Mat map_x(kSide, kSide, CV_32FC1, cv::Scalar(-10.0f));
  cv::Mat map_y(kSide, kSide, CV_32FC1, cv::Scalar(-10.0f));
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      Eigen::Vector3d d;
      if (ours2.kind(u, v) != PixelKind::kScene || !DefaultSimCamera()->Bearing({u, v}, &d))
        continue;
      map_x.at<float>(v, u) =
          static_cast<float>((std::atan2(d.y(), d.x()) + M_PI) / (2 * M_PI) * (kSide - 1));
      map_y.at<float>(v, u) = static_cast<float>(
          (std::asin(std::clamp(d.z(), -1.0, 1.0)) + M_PI / 2) / M_PI * (kSide - 1));
    }
  }
  cv::Mat fixed_xy, fixed_frac;
  cv::convertMaps(map_x, map_y, fixed_xy, fixed_frac, CV_16SC2);
  cv::Mat remapped(kSide, kSide, CV_8UC1);
  std::vector<std::uint8_t> image(static_cast<std::size_t>(kSide) * kSide);

  // A new pose every frame: a turn about the mirror axis and a walk across the room.
  auto render = [&](SceneRenderer& renderer) {
    return [&renderer, &image](int k) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(0.01 * k, Eigen::Vector3d(0.05, 0.02, 1.0).normalized())
              .toRotationMatrix();
      const Eigen::Vector3d t(std::fmod(3.0 * k, 4000.0) - 2000.0, 500.0 * std::sin(0.01 * k), 0.0);
      renderer.Render(R, t, image.data(), kSide, static_cast<std::uint64_t>(k));
    };
  };
  auto render_noncentral = [&](omnipolar::capture::NonCentralRenderer& renderer) {
    return [&renderer, &image](int k) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(0.01 * k, Eigen::Vector3d(0.05, 0.02, 1.0).normalized())
              .toRotationMatrix();
      const Eigen::Vector3d t(std::fmod(3.0 * k, 4000.0) - 2000.0, 500.0 * std::sin(0.01 * k), 0.0);
      renderer.Render(R, t, image.data(), kSide, static_cast<std::uint64_t>(k));
    };
  };
  auto remap = [&](int threads, bool fixed) {
    return [&, threads, fixed](int) {
      cv::setNumThreads(threads);
      if (fixed) {
        cv::remap(texture, remapped, fixed_xy, fixed_frac, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
      } else {
        cv::remap(texture, remapped, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
      }
    };
  };
  const auto name = [](const SceneRenderer& r) {
    return "omnipolar SceneRenderer " + std::string(omnipolar::SimdLevelName(r.simd()));
  };
  std::vector<Series> series = {
      {name(ours2), 2, render(ours2), {}},
      {"cv::remap, float maps", 2, remap(2, false), {}},
      {"cv::remap, fixed-point maps", 2, remap(2, true), {}},
      {name(ours1), 1, render(ours1), {}},
      {"cv::remap, float maps", 1, remap(1, false), {}},
      {"cv::remap, fixed-point maps", 1, remap(1, true), {}},
      {"omnipolar NonCentralRenderer", 2, render_noncentral(noncentral2), {}},
      {"omnipolar NonCentralRenderer", 1, render_noncentral(noncentral1), {}},
  };
  for (const auto& r : narrower) series.push_back({name(*r), r->options().threads, render(*r), {}});
  for (int r = 0; r < repeats; ++r) {
    for (Series& s : series) s.fps.push_back(FramesPerSecond(s.frame, seconds));
  }

  std::printf(
      "sim renderer vs cv::remap (OpenCV %s), 1024 x 1024 Mono8, room scene, noise 2 grey levels\n",
      CV_VERSION);
  std::printf("%zu scene pixels of %d (the rest: housing and the camera's reflection)\n",
              ours2.scene_pixel_count(), kSide * kSide);
  std::printf("set-up: scene %.0f ms, per-camera ray table %.0f ms (2 threads)\n",
              std::chrono::duration<double, std::milli>(scene_done - build_start).count(),
              std::chrono::duration<double, std::milli>(renderer_done - scene_done).count());
  std::printf("%d repeats of %.2f s, interleaved\n\n", repeats, seconds);
  std::printf("%-34s %7s %12s %12s %10s\n", "", "threads", "best fps", "median fps", "ours/peer");
  const double ours_best[3] = {0, *std::max_element(series[3].fps.begin(), series[3].fps.end()),
                               *std::max_element(series[0].fps.begin(), series[0].fps.end())};
  for (Series& s : series) {
    std::vector<double> sorted = s.fps;
    std::sort(sorted.begin(), sorted.end());
    const double best = sorted.back(), median = sorted[sorted.size() / 2];
    const bool is_ours = s.name.rfind("omnipolar", 0) == 0;
    if (is_ours) {
      std::printf("%-34s %7d %12.1f %12.1f %10s\n", s.name.c_str(), s.threads, best, median, "");
    } else {
      std::printf("%-34s %7d %12.1f %12.1f %10.2f\n", s.name.c_str(), s.threads, best, median,
                  ours_best[s.threads] / best);
    }
  }
  std::printf(
      "\nours/peer: best against best, ours with its widest build (the first omnipolar rows).\n"
      "Target: >= 60 frames/s on 2 threads.\n");
  const double central2 = *std::max_element(series[0].fps.begin(), series[0].fps.end());
  const double noncentral_best = *std::max_element(series[6].fps.begin(), series[6].fps.end());
  std::printf(
      "non-central path (the true camera misplaced by 0.8, -0.6, 1.5 mm and 0.5, -0.3 deg): "
      "%.1f ms per frame on 2 threads (%.2f x the central path's %.1f ms); its ray table %.0f "
      "ms\n",
      1e3 / noncentral_best, central2 / noncentral_best, 1e3 / central2,
      std::chrono::duration<double, std::milli>(noncentral_done - noncentral_start).count());

  // End to end: the sim:// backend free-running, frames taken by WaitFrame (render thread,
  // frame queue, buffer pool and all), measured after the table so that it disturbs nothing.
  omnipolar::capture::SimBackend sim("sim://", omnipolar::capture::SimOptions{});
  if (!sim.Open().ok() || !sim.Configure({}).ok() || !sim.Start().ok()) {
    std::printf("sim:// backend: could not start\n");
    return 1;
  }
  sim.WaitFrame(2000);
  const Clock::time_point start = Clock::now();
  int delivered = 0;
  while (Clock::now() - start < std::chrono::duration<double>(seconds * repeats / 2)) {
    if (sim.WaitFrame(2000).ok()) ++delivered;
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  std::printf(
      "sim:// backend, free-run, Mono8, noise 2: %.1f frames/s delivered by WaitFrame "
      "(%llu dropped by the queue)\n",
      delivered / elapsed, static_cast<unsigned long long>(sim.stats().dropped));
  return 0;
}
