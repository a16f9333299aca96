#include "pipeline/refine_sampson.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "geometry/essential.h"
#include "geometry/synthetic_scene.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

Motion TestMotion() {
  return Motion{testing::RotationAbout({0.1, -0.2, 1.0}, 0.3), Eigen::Vector3d(300, 80, 30)};
}

SyntheticScene NoiseFreeScene(const Camera& cam1, const Camera& cam2, int n) {
  SceneOptions options;
  options.num_points = n;
  options.seed = testing::SeedFromTestName();
  return MakeSyntheticScene(cam1, cam2, TestMotion(), options);
}

constexpr ModelId kModels[] = {ModelId::kHyperbolic, ModelId::kElliptic, ModelId::kParabolic,
                               ModelId::kUnified};

// How far inside the lens's valid field a pixel is: the determinant of the distortion's
// Jacobian at its lens point (1 without distortion, 0 at the fold).
double LensConditioning(const Camera& cam, const Eigen::Vector2d& u) {
  if (!cam.has_distortion()) return 1.0;
  Eigen::Vector2d undistorted;
  if (!cam.UndistortPixel(u, &undistorted)) return 0.0;
  const Eigen::Vector3d w = cam.K().inverse() * undistorted.homogeneous();
  return DistortJacobian(cam.distortion().data(), w.x() / cam.lens_scale(),
                         w.y() / cam.lens_scale())
      .determinant();
}

// The autodiff Jacobian against central differences of Camera::Bearing, over the whole mirror.
void ExpectJacobianMatchesDifferences(const Camera& cam) {
  const SyntheticScene scene = NoiseFreeScene(cam, cam, 200);
  // Step 1e-3 px: the truncation error (h^2/6 |b'''|) and the rounding (1e-16 / h) are both
  // below 1e-9 of |J| here; 1e-6 relative leaves room for the steeper rim of each mirror.
  constexpr double kStepPx = 1e-3, kRelTolerance = 1e-6;
  // Next to a distorted lens's fold the derivative grows without bound and central differences
  // stop measuring it (their truncation error grows as |b'''|): those pixels are left to
  // JetRayIsTheDoubleRay below, and at least half of the scene must remain.
  constexpr double kMinConditioning = 0.25;
  int checked = 0;
  for (Eigen::Index i = 0; i < scene.u1.rows(); ++i) {
    const Eigen::Vector2d u = scene.u1.row(i).transpose();
    if (LensConditioning(cam, u) < kMinConditioning) continue;
    ++checked;
    const auto o = ObserveBearing(cam, u);
    ASSERT_TRUE(o) << cam.model_name() << " row " << i;
    Eigen::Vector3d b;
    ASSERT_TRUE(cam.Bearing(u, &b));
    EXPECT_LT((o->bearing - b).norm(), 1e-15);
    Eigen::Matrix<double, 3, 2> numeric;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector3d plus, minus;
      ASSERT_TRUE(cam.Bearing(u + kStepPx * Eigen::Vector2d::Unit(k), &plus));
      ASSERT_TRUE(cam.Bearing(u - kStepPx * Eigen::Vector2d::Unit(k), &minus));
      numeric.col(k) = (plus - minus) / (2 * kStepPx);
    }
    EXPECT_LT((o->jacobian - numeric).norm(), kRelTolerance * numeric.norm())
        << cam.model_name() << " at " << u.transpose();
  }
  EXPECT_GE(checked, 100) << cam.model_name();
}

// Without and with lens distortion: with it the Jets pass through the Newton undistortion
// (Camera::RayFromPixel), whose derivative is the inverse of the distortion's Jacobian.
TEST(RefineSampson, BearingJacobianMatchesCentralDifferences) {
  for (const bool distorted : {false, true}) {
    for (const ModelId id : kModels) {
      const Camera plain = testing::TestCamera(id);
      const Camera cam =
          distorted ? testing::WithDistortion(plain, testing::TestDistortion(id)) : plain;
      SCOPED_TRACE(distorted ? "distorted" : "undistorted");
      ExpectJacobianMatchesDifferences(cam);
    }
  }
}

// The Jet and the double evaluations of the lens agree: the same ray to rounding.
TEST(RefineSampson, JetRayIsTheDoubleRay) {
  using Jet = ceres::Jet<double, 2>;
  for (const ModelId id : kModels) {
    const Camera cam =
        testing::WithDistortion(testing::TestCamera(id), testing::TestDistortion(id));
    const SyntheticScene scene = NoiseFreeScene(cam, cam, 100);
    for (Eigen::Index i = 0; i < scene.u1.rows(); ++i) {
      const Eigen::Vector2d u = scene.u1.row(i).transpose();
      Eigen::Vector3d ray;
      Eigen::Matrix<Jet, 3, 1> jet_ray;
      ASSERT_TRUE(cam.RayFromPixel(u, &ray));
      const Eigen::Matrix<Jet, 2, 1> jet_u(Jet(u.x(), 0), Jet(u.y(), 1));
      ASSERT_TRUE(cam.RayFromPixel(jet_u, &jet_ray));
      for (int k = 0; k < 3; ++k) {
        // The Jet path takes one more Newton step from the same root: a few ulps apart.
        EXPECT_NEAR(jet_ray(k).a, ray(k), 1e-13 * (1.0 + ray.norm())) << cam.model_name();
      }
    }
  }
}

TEST(RefineSampson, NoPixelNoObservation) {
  const Camera cam = testing::PaperHyperbolic();
  EXPECT_FALSE(ObserveBearing(cam, Eigen::Vector2d(-5000.0, 3.0)));
}

// The constraint's own 4-D gradient in pixels, by differences of f, independent of the
// Jacobians under test.
Eigen::Vector4d PixelGradient(const Camera& cam1, const Camera& cam2, const Eigen::Matrix3d& E,
                              const Eigen::Vector4d& u) {
  const auto f = [&](const Eigen::Vector4d& p) {
    Eigen::Vector3d b1, b2;
    EXPECT_TRUE(cam1.Bearing(p.head<2>(), &b1) && cam2.Bearing(p.tail<2>(), &b2));
    return b2.dot(E * b1);
  };
  constexpr double kStepPx = 1e-3;
  Eigen::Vector4d g;
  for (int k = 0; k < 4; ++k) {
    g(k) = (f(u + kStepPx * Eigen::Vector4d::Unit(k)) - f(u - kStepPx * Eigen::Vector4d::Unit(k))) /
           (2 * kStepPx);
  }
  return g;
}

// On the constraint surface the error is 0; a pair moved by d px along the surface normal has
// error d, and one moved along the surface keeps ~0: the error is the pixel distance.
TEST(RefineSampson, IsThePixelDistanceFromTheConstraint) {
  for (const ModelId id1 : kModels) {
    for (const ModelId id2 : {ModelId::kHyperbolic, ModelId::kParabolic}) {
      const Camera cam1 = testing::TestCamera(id1), cam2 = testing::TestCamera(id2);
      const Motion m = TestMotion();
      const Eigen::Vector3d t = m.t.normalized();
      const Eigen::Matrix3d E = m.R * Skew(t);
      const SyntheticScene scene = NoiseFreeScene(cam1, cam2, 50);
      for (Eigen::Index i = 0; i < scene.u1.rows(); ++i) {
        Eigen::Vector4d u;
        u << scene.u1.row(i).transpose(), scene.u2.row(i).transpose();
        const auto error_at = [&](const Eigen::Vector4d& p) {
          const auto o1 = ObserveBearing(cam1, p.head<2>());
          const auto o2 = ObserveBearing(cam2, p.tail<2>());
          EXPECT_TRUE(o1 && o2);
          return SampsonErrorPx<double>(m.R, t, *o1, *o2);
        };
        // Exact pixels: |r| is rounding (f ~ 1e-16 over a gradient ~ 1e-3 rad/px).
        EXPECT_LT(std::abs(error_at(u)), 1e-9) << cam1.model_name() << " row " << i;
        const Eigen::Vector4d normal = PixelGradient(cam1, cam2, E, u).normalized();
        constexpr double kDistancePx = 0.05;
        // First order in d: the curvature of the surface (pixels per radian ~ 1e2..1e3)
        // changes r by ~d^2 / radius, a relative 1e-3 at most here.
        EXPECT_NEAR(std::abs(error_at(u + kDistancePx * normal)), kDistancePx, 1e-3 * kDistancePx);
        Eigen::Vector4d along = Eigen::Vector4d(normal(1), -normal(0), normal(3), -normal(2));
        along -= along.dot(normal) * normal;
        EXPECT_LT(std::abs(error_at(u + kDistancePx * along.normalized())), 1e-3 * kDistancePx);
      }
    }
  }
}

TEST(RefineSampson, BatchMatchesOnePairAtATimeWithNanRows) {
  const Camera cam1 = testing::PaperHyperbolic(), cam2 = testing::TestParabolic();
  const SyntheticScene scene = NoiseFreeScene(cam1, cam2, 30);
  RowMatrixX2d u2 = scene.u2;
  u2.row(3) << 0.3, 0.2;  // the image corner: off the parabolic mirror
  u2(5, 0) = std::nan("");
  const Motion m = TestMotion();  // t of any length: used as a direction
  const RowMatrixX2d moved = u2 + RowMatrixX2d::Constant(30, 2, 0.25);  // off the surface
  const Eigen::VectorXd errors = SampsonErrorsPx(m, scene.u1, moved, cam1, cam2);
  ASSERT_EQ(errors.size(), 30);
  EXPECT_TRUE(std::isnan(errors(3)) && std::isnan(errors(5)));
  for (int i = 0; i < 30; ++i) {
    if (i == 3 || i == 5) continue;
    const auto o1 = ObserveBearing(cam1, scene.u1.row(i).transpose());
    const auto o2 = ObserveBearing(cam2, moved.row(i).transpose());
    ASSERT_TRUE(o1 && o2);
    EXPECT_EQ(errors(i), SampsonErrorPx<double>(m.R, m.t.normalized(), *o1, *o2));
    EXPECT_GT(std::abs(errors(i)), 0.0);
  }
  EXPECT_THROW(SampsonErrorsPx(m, scene.u1, u2.topRows(29), cam1, cam2), std::invalid_argument);
  EXPECT_THROW(SampsonErrorsPx(Motion{m.R, Eigen::Vector3d::Zero()}, scene.u1, u2, cam1, cam2),
               std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
