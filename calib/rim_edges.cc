#include "calib/rim_edges.h"

#include <algorithm>
#include <cmath>

namespace omnipolar {
namespace {

// Bilinear grey value at (u, v), which must lie in [0, W-1] x [0, H-1].
inline float Bilinear(const cv::Mat& gray, double u, double v) {
  const int x = std::min(static_cast<int>(u), gray.cols - 2);
  const int y = std::min(static_cast<int>(v), gray.rows - 2);
  const float fx = static_cast<float>(u - x), fy = static_cast<float>(v - y);
  const unsigned char* r0 = gray.ptr<unsigned char>(y) + x;
  const unsigned char* r1 = r0 + gray.step[0];
  const float top = r0[0] + fx * (r0[1] - r0[0]);
  const float bottom = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bottom - top);
}

// The interval of r for which origin + r dir lies inside the image (slab method); empty when
// lo > hi.
void InsideInterval(const cv::Mat& gray, const Eigen::Vector2d& origin, const Eigen::Vector2d& dir,
                    double* lo, double* hi) {
  const double size[2] = {gray.cols - 1.0, gray.rows - 1.0};
  for (int k = 0; k < 2; ++k) {
    if (std::abs(dir(k)) < 1e-12) {
      if (origin(k) < 0.0 || origin(k) > size[k]) *lo = 1.0, *hi = 0.0;
      continue;
    }
    const double t0 = -origin(k) / dir(k), t1 = (size[k] - origin(k)) / dir(k);
    *lo = std::max(*lo, std::min(t0, t1));
    *hi = std::min(*hi, std::max(t0, t1));
  }
}

}  // namespace

std::optional<RayEdge> EdgeAlongRay(const cv::Mat& gray, const Eigen::Vector2d& origin,
                                    const Eigen::Vector2d& dir, double r_min, double r_max,
                                    const RayEdgeOptions& options,
                                    std::vector<float>* derivatives) {
  const int half = std::max(1, static_cast<int>(std::ceil(3.0 * options.smoothing_px)));
  // The window needs `half` samples either side of every radius it tests; it is cut to the
  // part inside the image.
  double lo = std::max(0.0, r_min - half), hi = r_max + half;
  const Eigen::Vector2d across(-dir.y(), dir.x());
  const int w = std::max(0, options.across_half_width);
  InsideInterval(gray, origin - w * across, dir, &lo, &hi);
  InsideInterval(gray, origin + w * across, dir, &lo, &hi);
  if (!(hi > lo)) return std::nullopt;
  const int n = static_cast<int>(std::floor(hi - lo + 1e-9)) + 1;
  if (n < 2 * half + 3) return std::nullopt;
  RayEdge edge;
  edge.clipped = lo > std::max(0.0, r_min - half) + 1e-9 || hi < r_max + half - 1e-9;
  const Eigen::Vector2d start = origin + lo * dir;

  thread_local std::vector<float> profile, kernel, g;
  profile.resize(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = start + static_cast<double>(i) * dir;
    float sum = 0.0f;
    for (int j = -w; j <= w; ++j) {
      const Eigen::Vector2d q = p + static_cast<double>(j) * across;
      sum += Bilinear(gray, q.x(), q.y());
    }
    profile[i] = sum / static_cast<float>(2 * w + 1);
  }
  kernel.resize(2 * half + 1);
  const double s2 = options.smoothing_px * options.smoothing_px;
  double norm = 0.0;
  for (int k = -half; k <= half; ++k) {
    kernel[k + half] = static_cast<float>(k * std::exp(-0.5 * k * k / s2));
    norm += k * kernel[k + half];
  }
  for (float& k : kernel) k = static_cast<float>(k / norm);  // unit response to a unit ramp
  const int m = n - 2 * half;  // derivative samples i = half .. n-half-1
  g.resize(m);
  float strongest = 0.0f;
  for (int i = 0; i < m; ++i) {
    float acc = 0.0f;
    for (int k = 0; k <= 2 * half; ++k) acc += kernel[k] * profile[i + k];
    g[i] = std::abs(acc);
  }
  if (derivatives) derivatives->insert(derivatives->end(), g.begin(), g.end());
  // Only interior maxima count: one at the end of the window is not located.
  int best = -1;
  for (int i = 1; i + 1 < m; ++i) {
    if (g[i] >= g[i - 1] && g[i] > g[i + 1]) strongest = std::max(strongest, g[i]);
  }
  const float floor_strength = static_cast<float>(options.min_strength);
  if (!(strongest > floor_strength) || strongest <= 0.0f) return std::nullopt;
  if (options.pick == EdgePick::kStrongest) {
    for (int i = 1; i + 1 < m; ++i) {
      if (g[i] == strongest && g[i] > g[i + 1]) {
        best = i;
        break;
      }
    }
  } else if (options.pick == EdgePick::kInnermost) {
    for (int i = 1; i + 1 < m; ++i) {
      if (g[i] > floor_strength && g[i] >= g[i - 1] && g[i] > g[i + 1]) {
        best = i;
        break;
      }
    }
  } else {
    const float threshold =
        std::max(floor_strength, static_cast<float>(options.relative_strength) * strongest);
    for (int i = m - 2; i >= 1; --i) {
      if (g[i] >= threshold && g[i] >= g[i - 1] && g[i] > g[i + 1]) {
        best = i;
        break;
      }
    }
  }
  if (best < 0) return std::nullopt;
  const double a = g[best - 1], b = g[best], c = g[best + 1];
  const double denom = a - 2.0 * b + c;
  const double offset = denom < 0.0 ? std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) : 0.0;
  edge.radius = lo + half + best + offset;
  edge.strength = b;
  if (edge.radius < r_min || edge.radius > r_max) return std::nullopt;
  return edge;
}

}  // namespace omnipolar
