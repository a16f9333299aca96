#include "calib/board_detect.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

// A board seen through a catadioptric camera, rendered exactly: each pixel is the mean of
// 4x4 samples, each the board's colour where its ray meets the board plane. The truth is the
// projection of the board's inner corners, so no detector's convention enters it.
struct BoardScene {
  cv::Size pattern{6, 8};  // inner corners (cols, rows)
  double square_mm = 40.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // X_F = R X_board + t
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// The board faces F from `distance_mm` at (azimuth, elevation) of the mirror frame, turned by
// `roll_rad` in its own plane; its centre is on that line of sight.
BoardScene FacingBoard(double azimuth_rad, double elevation_rad, double distance_mm,
                       double roll_rad) {
  BoardScene scene;
  const Eigen::Vector3d toward(std::cos(elevation_rad) * std::cos(azimuth_rad),
                               std::cos(elevation_rad) * std::sin(azimuth_rad),
                               std::sin(elevation_rad));
  const Eigen::Vector3d z = -toward;  // the board's normal points at F
  const Eigen::Vector3d tangent(-std::sin(azimuth_rad), std::cos(azimuth_rad), 0.0);
  const Eigen::Vector3d x = Eigen::AngleAxisd(roll_rad, z) * tangent;
  scene.R.col(0) = x;
  scene.R.col(1) = z.cross(x);
  scene.R.col(2) = z;
  const Eigen::Vector3d middle((scene.pattern.width - 1) * scene.square_mm / 2,
                               (scene.pattern.height - 1) * scene.square_mm / 2, 0.0);
  scene.t = distance_mm * toward - scene.R * middle;
  return scene;
}

// Board colour at board coordinates (mm): squares round the inner corners, a white margin of
// one square, then nothing (-1).
double BoardGrey(const BoardScene& s, double x_mm, double y_mm) {
  const double i = std::floor(x_mm / s.square_mm), j = std::floor(y_mm / s.square_mm);
  if (i < -2 || j < -2 || i > s.pattern.width || j > s.pattern.height) return -1.0;
  if (i < -1 || j < -1 || i > s.pattern.width - 1 || j > s.pattern.height - 1) return 235.0;
  return (static_cast<int>(i + j) % 2 == 0) ? 25.0 : 230.0;
}

cv::Mat RenderBoard(const Camera& cam, const BoardScene& s, int width, int height,
                    double noise_grey, std::uint64_t seed) {
  cv::Mat image(height, width, CV_32F);
  const Eigen::Vector3d n = s.R.col(2);
  constexpr int kSub = 4;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      Eigen::Vector3d d;
      if (!cam.Bearing(Eigen::Vector2d(x, y), &d)) {
        image.at<float>(y, x) = 15.0f;  // beyond the mirror: the dark housing
        continue;
      }
      // A smooth scene round the board, so that the detector works on more than a flat field.
      const double background =
          110.0 + 40.0 * std::sin(3.0 * std::atan2(d.y(), d.x())) * std::cos(2.0 * d.z());
      double sum = 0.0;
      for (int k = 0; k < kSub * kSub; ++k) {
        const Eigen::Vector2d u(x + ((k % kSub) + 0.5) / kSub - 0.5,
                                y + ((k / kSub) + 0.5) / kSub - 0.5);
        double grey = background;
        if (cam.Bearing(u, &d) && d.dot(n) < 0.0) {
          const double depth = n.dot(s.t) / n.dot(d);
          const Eigen::Vector3d X = s.R.transpose() * (depth * d - s.t);
          const double board = BoardGrey(s, X.x(), X.y());
          if (board >= 0.0) grey = board;
        }
        sum += grey;
      }
      image.at<float>(y, x) = static_cast<float>(sum / (kSub * kSub));
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);  // the lens, beyond the pixel's box
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(noise_grey));
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) image.at<float>(y, x) += noise(rng);
  }
  cv::Mat out;
  image.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

RowMatrixX2d TrueCorners(const Camera& cam, const BoardScene& s) {
  RowMatrixX3d X(s.pattern.area(), 3);
  for (int r = 0; r < s.pattern.height; ++r) {
    for (int c = 0; c < s.pattern.width; ++c) {
      X.row(r * s.pattern.width + c) =
          (s.R * Eigen::Vector3d(c * s.square_mm, r * s.square_mm, 0.0) + s.t).transpose();
    }
  }
  return cam.Project(X);
}

// The largest corner error under the best of the grid's labellings (rows and/or columns
// reversed): OpenCV picks which corner comes first.
double LargestErrorPx(const RowMatrixX2d& found, const RowMatrixX2d& truth, cv::Size pattern) {
  double best = std::numeric_limits<double>::infinity();
  for (int flip = 0; flip < 4; ++flip) {
    double largest = 0.0;
    for (int r = 0; r < pattern.height; ++r) {
      for (int c = 0; c < pattern.width; ++c) {
        const int rr = (flip & 1) ? pattern.height - 1 - r : r;
        const int cc = (flip & 2) ? pattern.width - 1 - c : c;
        largest = std::max(
            largest,
            (found.row(rr * pattern.width + cc) - truth.row(r * pattern.width + c)).norm());
      }
    }
    best = std::min(best, largest);
  }
  return best;
}

// Corners of a sharp, anti-aliased board with noise of 2 grey levels, refined by cornerSubPix:
// ~0.05 px typical; the mirror curves the squares' edges inside a corner's window, and the worst
// of the 48 corners of a pose measured 0.08-0.18 px (0.28 px for the sector-based fit without
// the refinement). 0.3 px is below what the real sets' reference corners agree to (~0.5 px).
constexpr double kCornerTolerancePx = 0.3;

TEST(BoardDetect, UnifiedCameraBoardsRoundTheMirror) {
  const Camera cam = testing::TestUnified();
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  struct Pose {
    double azimuth_deg, elevation_deg, distance_mm, roll_deg;
  };
  for (const Pose& p : {Pose{20, 15, 700, 10}, Pose{150, 35, 800, -25}, Pose{260, 50, 650, 40}}) {
    SCOPED_TRACE("azimuth " + std::to_string(p.azimuth_deg) + " elevation " +
                 std::to_string(p.elevation_deg));
    const BoardScene scene = FacingBoard(p.azimuth_deg * M_PI / 180, p.elevation_deg * M_PI / 180,
                                         p.distance_mm, p.roll_deg * M_PI / 180);
    const cv::Mat image = RenderBoard(cam, scene, 1024, 1024, 2.0, seed);
    const BoardCorners corners = DetectBoardCorners(image, scene.pattern);
    ASSERT_TRUE(corners.found) << corners.reason;
    ASSERT_EQ(corners.corners_px.rows(), scene.pattern.area());
    EXPECT_LT(LargestErrorPx(corners.corners_px, TrueCorners(cam, scene), scene.pattern),
              kCornerTolerancePx)
        << corners.method;
  }
}

TEST(BoardDetect, HyperbolicMirrorBoardNearTheRim) {
  const Camera cam = testing::PaperHyperbolic();
  const BoardScene scene = FacingBoard(200 * M_PI / 180, 0.0, 900, 15 * M_PI / 180);
  const cv::Mat image = RenderBoard(cam, scene, 1024, 1024, 2.0, testing::SeedFromTestName());
  const BoardCorners corners = DetectBoardCorners(image, scene.pattern);
  ASSERT_TRUE(corners.found) << corners.reason;
  EXPECT_LT(LargestErrorPx(corners.corners_px, TrueCorners(cam, scene), scene.pattern),
            kCornerTolerancePx)
      << corners.method;
}

// Every detector alone finds the board; the classic one's corners are refined to sub-pixel.
TEST(BoardDetect, EachDetectorAlone) {
  const Camera cam = testing::TestUnified();
  const BoardScene scene = FacingBoard(60 * M_PI / 180, 30 * M_PI / 180, 650, 5 * M_PI / 180);
  const cv::Mat image = RenderBoard(cam, scene, 1024, 1024, 2.0, testing::SeedFromTestName());
  const RowMatrixX2d truth = TrueCorners(cam, scene);
  for (int which = 0; which < 3; ++which) {
    BoardDetectOptions options;
    options.sector_based = which == 0;
    options.sector_based_exhaustive = which == 1;
    options.classic = which == 2;
    const BoardCorners corners = DetectBoardCorners(image, scene.pattern, cv::Mat(), options);
    ASSERT_TRUE(corners.found) << which << ": " << corners.reason;
    EXPECT_EQ(corners.method, which == 0   ? "sector-based"
                              : which == 1 ? "sector-based exhaustive"
                                           : "classic");
    EXPECT_LT(LargestErrorPx(corners.corners_px, truth, scene.pattern), kCornerTolerancePx)
        << corners.method;
  }
}

TEST(BoardDetect, MaskKeepsOrRefusesTheBoard) {
  const Camera cam = testing::TestUnified();
  const BoardScene scene = FacingBoard(300 * M_PI / 180, 25 * M_PI / 180, 700, 0.0);
  const cv::Mat image = RenderBoard(cam, scene, 1024, 1024, 2.0, testing::SeedFromTestName());
  const RowMatrixX2d truth = TrueCorners(cam, scene);
  const Eigen::Vector2d middle = truth.colwise().mean().transpose();

  // A disc round the board: found, the same corners as without a mask.
  cv::Mat around = cv::Mat::zeros(image.size(), CV_8U);
  cv::circle(around, cv::Point(static_cast<int>(middle.x()), static_cast<int>(middle.y())), 220,
             cv::Scalar(255), cv::FILLED);
  const BoardCorners kept = DetectBoardCorners(image, scene.pattern, around);
  ASSERT_TRUE(kept.found) << kept.reason;
  EXPECT_LT(LargestErrorPx(kept.corners_px, truth, scene.pattern), kCornerTolerancePx);

  // The same disc cut out: the board is gone.
  cv::Mat without = 255 - around;
  BoardDetectOptions quick;  // the exhaustive and classic searches take seconds to give up
  quick.sector_based_exhaustive = quick.classic = false;
  const BoardCorners refused = DetectBoardCorners(image, scene.pattern, without, quick);
  EXPECT_FALSE(refused.found);
  EXPECT_FALSE(refused.reason.empty());

  const BoardCorners nothing =
      DetectBoardCorners(image, scene.pattern, cv::Mat::zeros(image.size(), CV_8U));
  EXPECT_FALSE(nothing.found);
  EXPECT_NE(nothing.reason.find("mask"), std::string::npos) << nothing.reason;
}

TEST(BoardDetect, NoBoardAndWrongPatternSize) {
  const Camera cam = testing::TestUnified();
  BoardScene scene = FacingBoard(0.0, 30 * M_PI / 180, 700, 0.0);
  const cv::Mat image = RenderBoard(cam, scene, 640, 640, 2.0, 7);
  // The sector-based detector alone (the others take seconds to give up on a 640 px image).
  BoardDetectOptions quick;
  quick.sector_based_exhaustive = quick.classic = false;
  const BoardCorners wrong = DetectBoardCorners(image, cv::Size(5, 8), cv::Mat(), quick);
  EXPECT_FALSE(wrong.found);
  EXPECT_NE(wrong.reason.find("5x8"), std::string::npos) << wrong.reason;

  cv::Mat blank(240, 320, CV_8U, cv::Scalar(128));
  cv::randn(blank, 128, 10);
  const BoardCorners none = DetectBoardCorners(blank, cv::Size(6, 8));
  EXPECT_FALSE(none.found);
  EXPECT_TRUE(none.method.empty());
  EXPECT_EQ(none.corners_px.rows(), 0);
}

TEST(BoardDetect, BadInputThrows) {
  const cv::Mat grey(64, 64, CV_8U, cv::Scalar(0));
  EXPECT_THROW(DetectBoardCorners(cv::Mat(), cv::Size(6, 8)), std::invalid_argument);
  EXPECT_THROW(DetectBoardCorners(cv::Mat(64, 64, CV_32F), cv::Size(6, 8)), std::invalid_argument);
  EXPECT_THROW(DetectBoardCorners(grey, cv::Size(2, 8)), std::invalid_argument);
  EXPECT_THROW(DetectBoardCorners(grey, cv::Size(6, 8), cv::Mat(32, 64, CV_8U)),
               std::invalid_argument);
  BoardDetectOptions none;
  none.sector_based = none.sector_based_exhaustive = none.classic = false;
  EXPECT_THROW(DetectBoardCorners(grey, cv::Size(6, 8), cv::Mat(), none), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
