#include "calib/rim_ellipse_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

Eigen::Matrix2d Shape(const Ellipse& e) {
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(e.angle_rad).toRotationMatrix();
  return R * Eigen::Vector2d(e.semi_major, e.semi_minor).asDiagonal() * R.transpose();
}

TEST(RimEllipseFit, DistanceIsOrthogonal) {
  const Ellipse e{{100.0, 50.0}, 80.0, 40.0, 0.4};
  const Eigen::Matrix2d S = Shape(e);
  for (double t0 = 0.0; t0 < 2.0 * M_PI; t0 += 0.3) {
    const Eigen::Vector2d u(std::cos(t0), std::sin(t0));
    const Eigen::Vector2d on = e.center + S * u;
    const Eigen::Vector2d tangent = S * Eigen::Vector2d(-u.y(), u.x());
    const Eigen::Vector2d outward = Eigen::Vector2d(tangent.y(), -tangent.x()).normalized();
    double t;
    // A point 3 px along the outward normal is 3 px away (the curvature radius here is > 3 px).
    EXPECT_NEAR(EllipseDistance(e.center, S, on + 3.0 * outward, &t), 3.0, 1e-9);
    EXPECT_NEAR(EllipseDistance(e.center, S, on - 3.0 * outward, &t), -3.0, 1e-9);
  }
}

TEST(RimEllipseFit, RecoversATiltedRimFromNoisyPoints) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 0.3);
  const Ellipse truth{{520.0, 505.0}, 410.0, 396.0, 0.7};
  const Eigen::Matrix2d S = Shape(truth);
  RowMatrixX2d points(360, 2);
  for (int i = 0; i < 360; ++i) {
    const double t = 2.0 * M_PI * i / 360;
    const Eigen::Vector2d u(std::cos(t), std::sin(t));
    const Eigen::Vector2d tangent = S * Eigen::Vector2d(-u.y(), u.x());
    const Eigen::Vector2d n = Eigen::Vector2d(tangent.y(), -tangent.x()).normalized();
    points.row(i) = (truth.center + S * u + normal(rng) * n).transpose();
  }
  const auto fit = GeometricEllipseFit(points, Circle{{515.0, 500.0}, 400.0}, 0.0);
  ASSERT_TRUE(fit);
  // 360 points with 0.3 px noise: the centre's sigma is ~0.3 * sqrt(2 / 360) = 0.02 px; allow 5x.
  EXPECT_LT((fit->ellipse.center - truth.center).norm(), 0.1);
  EXPECT_NEAR(fit->ellipse.semi_major, truth.semi_major, 0.1);
  EXPECT_NEAR(fit->ellipse.semi_minor, truth.semi_minor, 0.1);
  EXPECT_NEAR(fit->ellipse.angle_rad, truth.angle_rad, 0.02);  // 14 px of axis difference
  EXPECT_NEAR(fit->rms_px, 0.3, 0.05);
  EXPECT_GT(fit->covariance(0, 0), 0.0);
  EXPECT_LT(std::sqrt(fit->covariance(0, 0)), 0.05);
}

}  // namespace
}  // namespace omnipolar
