#include "geometry/synthetic_scene.h"

#include <random>
#include <sstream>
#include <vector>

#include "geometry/check.h"

namespace omnipolar {
namespace {

// Draws per wanted point before giving up: enough when the views share 1 % of the sphere.
constexpr int kDrawsPerPoint = 1000;

Eigen::Vector3d RandomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d d;
  do {
    d = Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
  } while (d.norm() < 1e-6);
  return d.normalized();
}

bool OnSensor(const Eigen::Vector2d& u, const SceneOptions& options) {
  return (options.image_width_px <= 0 || (u.x() >= 0.0 && u.x() < options.image_width_px)) &&
         (options.image_height_px <= 0 || (u.y() >= 0.0 && u.y() < options.image_height_px));
}

// A pixel with noise that still back-projects to the mirror.
bool Noisy(const Camera& cam, const Eigen::Vector2d& u, double sigma, std::mt19937_64& rng,
           Eigen::Vector2d* out) {
  std::normal_distribution<double> normal(0.0, sigma);
  for (int attempt = 0; attempt < 20; ++attempt) {
    const Eigen::Vector2d candidate = u + Eigen::Vector2d(normal(rng), normal(rng));
    Eigen::Vector3d m;
    if (cam.Backproject(candidate, &m)) {
      *out = candidate;
      return true;
    }
  }
  return false;
}

}  // namespace

void SceneOptions::Check() const {
  std::ostringstream out;
  if (num_points < 1)
    out << "num_points must be >= 1, got " << num_points;
  else if (!(min_distance_mm > 0.0) || !(max_distance_mm >= min_distance_mm))
    out << "distances must satisfy 0 < min_distance_mm <= max_distance_mm, got " << min_distance_mm
        << " and " << max_distance_mm;
  else if (!(noise_px >= 0.0) || !std::isfinite(noise_px))
    out << "noise_px must be finite and >= 0, got " << noise_px;
  else if (!(outlier_fraction >= 0.0 && outlier_fraction <= 1.0))
    out << "outlier_fraction must be in [0, 1], got " << outlier_fraction;
  if (!out.str().empty()) ThrowInvalid(out.str());
}

SyntheticScene MakeSyntheticScene(const Camera& cam1, const Camera& cam2, const Motion& motion,
                                  const SceneOptions& options) {
  options.Check();
  CheckRotation(motion.R, "R");
  CheckFinite(motion.t, "t");
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> distance(options.min_distance_mm, options.max_distance_mm);
  std::uniform_real_distribution<double> unit(0.0, 1.0);

  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2d> u1t, u2t, u1n, u2n;
  std::vector<bool> inlier;
  const long max_draws = static_cast<long>(kDrawsPerPoint) * options.num_points;
  for (long draw = 0; draw < max_draws && static_cast<int>(X.size()) < options.num_points; ++draw) {
    const Eigen::Vector3d X1 = distance(rng) * RandomDirection(rng);
    const Eigen::Vector3d X2 = motion.R * (X1 - motion.t);
    Eigen::Vector2d p1, p2, n1, n2;
    if (!cam1.Project(X1, &p1) || !cam2.Project(X2, &p2)) continue;
    if (!OnSensor(p1, options) || !OnSensor(p2, options)) continue;
    if (!Noisy(cam1, p1, options.noise_px, rng, &n1)) continue;
    const bool is_inlier = unit(rng) >= options.outlier_fraction;
    if (is_inlier) {
      if (!Noisy(cam2, p2, options.noise_px, rng, &n2)) continue;
    } else {
      // An outlier is the image of a random direction: somewhere on the mirror, unrelated to X.
      if (!cam2.Project(RandomDirection(rng), &n2) || !OnSensor(n2, options)) continue;
    }
    X.push_back(X1);
    u1t.push_back(p1), u2t.push_back(p2), u1n.push_back(n1), u2n.push_back(n2);
    inlier.push_back(is_inlier);
  }
  if (static_cast<int>(X.size()) < options.num_points) {
    std::ostringstream out;
    out << "found only " << X.size() << " of " << options.num_points
        << " points imaged by both cameras in " << max_draws
        << " draws: the views hardly overlap for this motion";
    ThrowInvalid(out.str());
  }
  SyntheticScene scene;
  scene.motion = motion;
  const Eigen::Index n = options.num_points;
  scene.X1.resize(n, 3);
  scene.u1_true.resize(n, 2), scene.u2_true.resize(n, 2);
  scene.u1.resize(n, 2), scene.u2.resize(n, 2);
  scene.inlier.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    scene.X1.row(i) = X[i];
    scene.u1_true.row(i) = u1t[i], scene.u2_true.row(i) = u2t[i];
    scene.u1.row(i) = u1n[i], scene.u2.row(i) = u2n[i];
    scene.inlier(i) = inlier[i];
  }
  return scene;
}

}  // namespace omnipolar
