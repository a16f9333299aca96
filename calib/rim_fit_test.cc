#include "calib/rim_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "calib/rim_synthetic.h"

namespace omnipolar {
namespace {

// The benchmark's target and what a 360-ray fit can reach: edge points on these images scatter
// by ~0.1 px, so the centre's sigma is ~0.1 * sqrt(2 / 360) ~ 0.01 px; 0.05 px leaves room for
// the bias of JPEG-free but vignetted, glared, textured images and is still 20x below what the
// Hough transform gives (see bench/rim_fit_vs_hough.py).
constexpr double kCenterTolerancePx = 0.05;
constexpr double kRadiusTolerancePx = 0.1;  // the radius also carries the blur's tiny shrink

TEST(RimFit, FullRimWithReflectionGlareAndTexture) {
  RimImageSpec spec;
  spec.center = {517.3, 503.8};
  spec.semi_major = spec.semi_minor = 402.6;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    spec.seed = seed;
    const auto rim = FitRim(RenderRimImage(spec));
    ASSERT_TRUE(rim);
    EXPECT_LT((rim->circle.circle.center - spec.center).norm(), kCenterTolerancePx);
    EXPECT_NEAR(rim->circle.circle.radius, spec.semi_major, kRadiusTolerancePx);
    EXPECT_GT(rim->points.rows(), 300);  // nearly every ray finds the rim
    // The reported sigma is small but not zero, and the error is within a few sigma of it.
    const double sigma = std::sqrt(rim->circle.covariance(0, 0));
    EXPECT_GT(sigma, 1e-4);
    EXPECT_LT(std::abs(rim->circle.circle.center.x() - spec.center.x()), 5.0 * sigma + 0.01);
  }
}

TEST(RimFit, RimCutByTheTopAndBottomBorders) {
  RimImageSpec spec;
  spec.width = 1024, spec.height = 768;
  spec.center = {516.2, 385.1};
  spec.semi_major = spec.semi_minor = 452.0;  // larger than half the height: partial arcs
  spec.blur_px = 2.0;
  spec.seed = 5;
  const auto rim = FitRim(RenderRimImage(spec));
  ASSERT_TRUE(rim);
  // About 60 % of the rim is visible; the centre is less constrained along v.
  EXPECT_LT((rim->circle.circle.center - spec.center).norm(), 2.0 * kCenterTolerancePx);
  EXPECT_NEAR(rim->circle.circle.radius, spec.semi_major, 2.0 * kRadiusTolerancePx);
  for (Eigen::Index i = 0; i < rim->points.rows(); ++i) {
    EXPECT_GE(rim->points(i, 1), 0.0);
    EXPECT_LE(rim->points(i, 1), 767.0);
  }
}

TEST(RimFit, CentreOutsideTheFrameCentreAndASmallGuess) {
  RimImageSpec spec;
  spec.center = {430.0, 600.0};
  spec.semi_major = spec.semi_minor = 380.0;
  spec.seed = 9;
  RimOptions options;
  options.center_guess = Eigen::Vector2d(440.0, 590.0);
  const auto rim = FitRim(RenderRimImage(spec), options);
  ASSERT_TRUE(rim);
  EXPECT_LT((rim->circle.circle.center - spec.center).norm(), kCenterTolerancePx);
}

TEST(RimFit, TiltedCameraGivesAnEllipse) {
  RimImageSpec spec;
  spec.center = {509.0, 514.0};
  spec.semi_major = 405.0, spec.semi_minor = 395.0, spec.angle_rad = 0.5;
  spec.seed = 11;
  RimOptions options;
  options.fit_ellipse = true;
  const auto rim = FitRim(RenderRimImage(spec), options);
  ASSERT_TRUE(rim);
  ASSERT_TRUE(rim->ellipse);
  const Ellipse& e = rim->ellipse->ellipse;
  EXPECT_LT((e.center - spec.center).norm(), kCenterTolerancePx);
  EXPECT_NEAR(e.semi_major, spec.semi_major, kRadiusTolerancePx);
  EXPECT_NEAR(e.semi_minor, spec.semi_minor, kRadiusTolerancePx);
  EXPECT_NEAR(e.angle_rad, spec.angle_rad, 0.01);  // 10 px of axis difference: well defined
  // A circle cannot follow a 5 px ellipticity: its residuals are ~2.5 px rms, the ellipse's
  // are at the noise level.
  EXPECT_LT(rim->ellipse->rms_px, 0.2);
}

TEST(RimFit, NoRimIsReported) {
  cv::Mat flat(512, 512, CV_8UC1, cv::Scalar(128));
  EXPECT_FALSE(FitRim(flat));
  RimImageSpec spec;
  spec.width = spec.height = 512;
  spec.center = {255.5, 255.5};
  spec.semi_major = spec.semi_minor = 200.0;
  spec.inside_grey = spec.outside_grey = 80.0;  // texture only, no mirror boundary
  spec.glare_spots = 0;
  spec.reflection_fraction = 0.04;  // the reflection is a circle too: below min_radius
  spec.vignetting = 0.0;            // else the darkened mirror edge is a rim after all
  EXPECT_FALSE(FitRim(RenderRimImage(spec)));
}

TEST(RimFit, BadInputThrows) {
  EXPECT_THROW(FitRim(cv::Mat(100, 100, CV_32FC1)), std::invalid_argument);
  EXPECT_THROW(FitRim(cv::Mat(10, 10, CV_8UC1)), std::invalid_argument);
  RimOptions options;
  options.num_rays = 3;
  EXPECT_THROW(FitRim(cv::Mat(100, 100, CV_8UC1), options), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
