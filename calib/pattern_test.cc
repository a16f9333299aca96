#include "calib/pattern.h"

#include <gtest/gtest.h>

#include <cmath>

#include "calib/alignment_model.h"

namespace omnipolar {
namespace {

HyperbolicCamera PaperCamera() {
  Eigen::Matrix3d K;
  K << 1235.0, 0.0, 511.5, 0.0, 1235.0, 511.5, 0.0, 0.0, 1.0;
  return HyperbolicCamera(28.1, 23.4, K, Eigen::Matrix3d::Identity(), 30.0);
}

// The pattern's curves are what they claim: back-projected, every vertex of an elevation
// circle has that elevation and every vertex of a radial line that azimuth (to round-off of
// the projection round trip, ~1e-9 rad).
TEST(Pattern, CurvesHaveTheirElevationAndAzimuth) {
  const HyperbolicCamera cam = PaperCamera();
  const PatternPolylines pattern = RenderPattern(cam);
  ASSERT_EQ(pattern.rim.size(), 1u);
  EXPECT_GT(pattern.elevation_circles.size(), 3u);
  EXPECT_EQ(pattern.azimuth_lines.size(), 12u);
  for (size_t i = 0; i < pattern.elevation_circles.size(); ++i) {
    const RowMatrixX3d d = cam.Bearing(pattern.elevation_circles[i]);
    for (Eigen::Index k = 0; k < d.rows(); ++k) {
      EXPECT_NEAR(std::asin(d(k, 2)) * 180 / M_PI, pattern.elevation_of_circle_deg[i], 1e-7);
    }
  }
  for (size_t i = 0; i < pattern.azimuth_lines.size(); ++i) {
    const RowMatrixX3d d = cam.Bearing(pattern.azimuth_lines[i]);
    for (Eigen::Index k = 0; k < d.rows(); ++k) {
      const double az = std::atan2(d(k, 1), d(k, 0)) * 180 / M_PI;
      EXPECT_NEAR(std::remainder(az - pattern.azimuth_of_line_deg[i], 360.0), 0.0, 1e-7);
    }
  }
}

EllipticCamera AnEllipticCamera() {
  Eigen::Matrix3d K;
  K << 540.0, 0.0, 511.5, 0.0, 540.0, 511.5, 0.0, 0.0, 1.0;
  return EllipticCamera(30.0, 20.0, K, Eigen::Matrix3d::Identity(), 18.0);
}

// The non-central projector with no misplacement is the central camera, for both mirrors.
void ExpectCentral(const Camera& cam) {
  const MisplacedCamera exact(cam, Misplacement{});
  int compared = 0;
  for (double e = -70; e <= 30; e += 10) {
    for (double a = 0; a < 360; a += 45) {
      const Eigen::Vector3d d(std::cos(e * M_PI / 180) * std::cos(a * M_PI / 180),
                              std::cos(e * M_PI / 180) * std::sin(a * M_PI / 180),
                              std::sin(e * M_PI / 180));
      Eigen::Vector2d u_central, u_solved;
      if (!cam.Project(1e6 * d, &u_central)) continue;
      ASSERT_TRUE(exact.ProjectDirection(d, &u_solved)) << cam.model_name() << e << " " << a;
      // Newton converges to 1e-12 mm on the mirror; 1e-6 px leaves room for the far point
      // (1e6 mm) standing in for the direction in Camera::Project.
      EXPECT_LT((u_central - u_solved).norm(), 1e-6);
      ++compared;
    }
  }
  EXPECT_GT(compared, 30);
  const RowMatrixX2d rim_exact = exact.RimPixels(90), rim_central = cam.RimPixels(90);
  EXPECT_LT((rim_exact - rim_central).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Pattern, MisplacedCameraWithoutMisplacementIsTheCentralOne) {
  ExpectCentral(PaperCamera());
  ExpectCentral(AnEllipticCamera());
}

TEST(Pattern, SplitAtNaNKeepsImagedPieces) {
  RowMatrixX2d s(6, 2);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  s << 0, 0, 1, 1, nan, nan, 3, 3, 4, 4, 5, 5;
  const auto open = SplitAtNaN(s, false);
  ASSERT_EQ(open.size(), 2u);
  EXPECT_EQ(open[0].rows(), 2);
  EXPECT_EQ(open[1].rows(), 3);
  const auto closed = SplitAtNaN(s, true);  // 3,4,5 continue into 0,1
  ASSERT_EQ(closed.size(), 1u);
  EXPECT_EQ(closed[0].rows(), 5);
}

TEST(Pattern, DrawnOverAFrame) {
  const HyperbolicCamera cam = PaperCamera();
  const cv::Mat frame(1024, 1024, CV_8UC1, cv::Scalar(0));
  const cv::Mat drawn = DrawPattern(frame, RenderPattern(cam));
  ASSERT_EQ(drawn.type(), CV_8UC3);
  const RowMatrixX2d rim = cam.RimPixels(8);
  const cv::Vec3b at = drawn.at<cv::Vec3b>(static_cast<int>(std::lround(rim(0, 1))),
                                           static_cast<int>(std::lround(rim(0, 0))));
  EXPECT_GT(at[0], 100);  // red, RGB order
  EXPECT_LT(at[2], 60);
  EXPECT_THROW(DrawPattern(cv::Mat(10, 10, CV_32F), RenderPattern(cam)), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
