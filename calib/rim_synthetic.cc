#include "calib/rim_synthetic.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "calib/rim_ellipse_fit.h"

namespace omnipolar {
namespace {

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

struct Wedge {
  double azimuth0, azimuth1, radius0, radius1, gain;
};

struct Glare {
  Eigen::Vector2d at;
  double sigma, peak;
};

}  // namespace

cv::Mat RenderRimImage(const RimImageSpec& spec) {
  std::mt19937 rng(spec.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(spec.angle_rad).toRotationMatrix();
  const Eigen::Matrix2d S =
      R * Eigen::Vector2d(spec.semi_major, spec.semi_minor).asDiagonal() * R.transpose();
  const Eigen::Matrix2d S_inv = S.inverse();
  std::vector<Wedge> wedges;
  for (int i = 0; i < spec.wedges; ++i) {
    const double a0 = 2.0 * M_PI * uniform(rng), width = 0.2 + 0.6 * uniform(rng);
    const double r0 = spec.reflection_fraction + 0.1 + 0.3 * uniform(rng);
    const double r1 = std::min(0.92, r0 + 0.2 + 0.4 * uniform(rng));
    wedges.push_back({a0, a0 + width, r0, r1, 0.4 + 0.9 * uniform(rng)});
  }
  std::vector<Glare> glares;
  for (int i = 0; i < spec.glare_spots; ++i) {
    const double a = 2.0 * M_PI * uniform(rng), r = 0.4 + 0.45 * uniform(rng);
    glares.push_back({spec.center + S * Eigen::Vector2d(r * std::cos(a), r * std::sin(a)),
                      3.0 + 8.0 * uniform(rng), 255.0});
  }
  std::normal_distribution<double> noise(0.0, spec.noise_grey);
  const double blur = std::max(spec.blur_px, 1e-3);
  cv::Mat image(spec.height, spec.width, CV_8UC1);
  for (int v = 0; v < spec.height; ++v) {
    unsigned char* row = image.ptr<unsigned char>(v);
    for (int u = 0; u < spec.width; ++u) {
      const Eigen::Vector2d p(u, v);
      const Eigen::Vector2d q = S_inv * (p - spec.center);  // unit circle coordinates
      const double rho = q.norm();
      // The exact distance only where the blur reaches; elsewhere the side is enough.
      double d = (rho - 1.0) * spec.semi_minor;
      if (std::abs((rho - 1.0) * spec.semi_major) < 8.0 * blur + 2.0) {
        double t;
        d = EllipseDistance(spec.center, S, p, &t);
      }
      double inside = spec.inside_grey * (1.0 - spec.vignetting * std::min(rho * rho, 1.0));
      const double azimuth = std::atan2(q.y(), q.x());
      for (const Wedge& w : wedges) {
        const double da = std::remainder(azimuth - w.azimuth0, 2.0 * M_PI);
        const double rel = da < 0 ? da + 2.0 * M_PI : da;
        if (rel < w.azimuth1 - w.azimuth0 && rho > w.radius0 && rho < w.radius1) {
          inside *= w.gain;
        }
      }
      // The reflection: dark inside reflection_fraction, blurred like the rim.
      const double reflection_d = (rho - spec.reflection_fraction) * spec.semi_minor;
      inside = 15.0 + (inside - 15.0) * Phi(reflection_d / blur);
      for (const Glare& g : glares) {
        inside += g.peak * std::exp(-0.5 * (p - g.at).squaredNorm() / (g.sigma * g.sigma));
      }
      const double value =
          spec.outside_grey + (inside - spec.outside_grey) * Phi(-d / blur) + noise(rng);
      row[u] = static_cast<unsigned char>(std::clamp(std::lround(value), 0l, 255l));
    }
  }
  return image;
}

}  // namespace omnipolar
