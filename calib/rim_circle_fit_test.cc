#include "calib/rim_circle_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

RowMatrixX2d PointsOnArc(const Circle& c, int n, double from_rad, double to_rad, double noise_px,
                         std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, noise_px);
  RowMatrixX2d points(n, 2);
  for (int i = 0; i < n; ++i) {
    const double a = from_rad + (to_rad - from_rad) * i / (n - 1);
    const double r = c.radius + normal(rng);
    points.row(i) << c.center.x() + r * std::cos(a), c.center.y() + r * std::sin(a);
  }
  return points;
}

TEST(RimCircleFit, ExactPointsGiveTheCircle) {
  const Circle truth{{612.3, 498.7}, 401.2};
  std::mt19937_64 rng(1);
  const RowMatrixX2d points = PointsOnArc(truth, 50, 0.0, 2.0 * M_PI, 0.0, rng);
  const auto kasa = KasaCircle(points);
  ASSERT_TRUE(kasa);
  // Exact points: both fits are exact up to rounding of ~1e3 px values.
  EXPECT_NEAR((kasa->center - truth.center).norm(), 0.0, 1e-8);
  const auto fit = GeometricCircleFit(points, Circle{{600, 500}, 390}, 0.0);
  ASSERT_TRUE(fit);
  EXPECT_NEAR((fit->circle.center - truth.center).norm(), 0.0, 1e-9);
  EXPECT_NEAR(fit->circle.radius, truth.radius, 1e-9);
  EXPECT_LT(fit->rms_px, 1e-9);
}

// On a short noisy arc the algebraic fit is biased (Kasa shrinks the radius); the geometric fit
// is not, and its covariance predicts its scatter.
TEST(RimCircleFit, GeometricFitOnAShortArcIsUnbiasedAndItsSigmaIsRight) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const Circle truth{{512.0, 384.0}, 450.0};
  constexpr int kTrials = 300;
  double kasa_radius_error = 0.0, geo_radius_error = 0.0, sum_sq_normalised = 0.0;
  for (int t = 0; t < kTrials; ++t) {
    const RowMatrixX2d points = PointsOnArc(truth, 60, -0.6, 0.6, 1.0, rng);
    const auto kasa = KasaCircle(points);
    ASSERT_TRUE(kasa);
    const auto fit = GeometricCircleFit(points, *kasa, 0.0);
    ASSERT_TRUE(fit);
    kasa_radius_error += (kasa->radius - truth.radius) / kTrials;
    geo_radius_error += (fit->circle.radius - truth.radius) / kTrials;
    const double err = fit->circle.center.x() - truth.center.x();
    sum_sq_normalised += err * err / fit->covariance(0, 0);
  }
  // Kasa's bias on this arc is several px; the geometric mean error must be far smaller (its
  // standard error over 300 trials is ~0.3 px here).
  EXPECT_GT(std::abs(kasa_radius_error), 2.0 * std::abs(geo_radius_error));
  EXPECT_LT(std::abs(geo_radius_error), 1.0);
  // Normalised squared errors average 1 when the covariance is right; 300 trials give
  // ~+-0.16 (chi^2 with 300 dof), so 0.7..1.4 allows for the fit's nonlinearity.
  EXPECT_GT(sum_sq_normalised / kTrials, 0.7);
  EXPECT_LT(sum_sq_normalised / kTrials, 1.4);
}

TEST(RimCircleFit, RansacRejectsOutliers) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const Circle truth{{500.0, 520.0}, 380.0};
  RowMatrixX2d points = PointsOnArc(truth, 200, 0.0, 2.0 * M_PI, 0.3, rng);
  std::uniform_real_distribution<double> anywhere(0.0, 1000.0);
  for (int i = 0; i < 200; i += 3) points.row(i) << anywhere(rng), anywhere(rng);  // 1/3 bad
  std::vector<char> mask;
  const auto ransac = RansacCircle(points, 2.0, 50.0, 2000.0, 300, 7u, &mask);
  ASSERT_TRUE(ransac);
  int bad_taken = 0;
  for (int i = 0; i < 200; i += 3) bad_taken += mask[i];
  EXPECT_LE(bad_taken, 3);  // a random point falls within 2 px of the circle ~1 % of the time
  EXPECT_LT((ransac->center - truth.center).norm(), 2.0);
}

TEST(RimCircleFit, DegenerateInputIsRefused) {
  RowMatrixX2d line(5, 2);
  for (int i = 0; i < 5; ++i) line.row(i) << i, 2.0 * i;
  EXPECT_FALSE(KasaCircle(line));
  EXPECT_FALSE(CircleThrough({0, 0}, {1, 1}, {2, 2}));
  EXPECT_FALSE(GeometricCircleFit(line.topRows(3), Circle{{0, 0}, 1}, 0.0));
}

}  // namespace
}  // namespace omnipolar
