#include "calib/board_pose.h"

#include <gtest/gtest.h>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

// Exact bearings: the DLT is exact up to rounding on a well-conditioned 8 x 6 board.
constexpr double kRotationTolerance = 1e-9;
constexpr double kTranslationTolerance_mm = 1e-7;

RowMatrixX2d Board(int cols, int rows, double square_mm) {
  RowMatrixX2d xy(cols * rows, 2);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) xy.row(r * cols + c) << c * square_mm, r * square_mm;
  }
  return xy;
}

TEST(BoardPoseFromBearings, RecoversAnExactPoseAllAroundTheViewpoint) {
  const RowMatrixX2d xy = Board(8, 6, 30.0);
  for (const Eigen::Vector3d axis :
       {Eigen::Vector3d(1, 0.2, 0), Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(0.3, -1, 2)}) {
    for (const Eigen::Vector3d t : {Eigen::Vector3d(500, 0, -300), Eigen::Vector3d(-50, 80, 900),
                                    Eigen::Vector3d(0, -700, 100)}) {
      const Eigen::Matrix3d R = testing::RotationAbout(axis, 2.1);
      RowMatrixX3d d(xy.rows(), 3);
      for (Eigen::Index i = 0; i < xy.rows(); ++i) {
        d.row(i) = (R * Eigen::Vector3d(xy(i, 0), xy(i, 1), 0.0) + t).normalized().transpose();
      }
      const auto pose = BoardPoseFromBearings(xy, d);
      ASSERT_TRUE(pose.has_value());
      EXPECT_LT((pose->R - R).cwiseAbs().maxCoeff(), kRotationTolerance);
      EXPECT_LT((pose->t - t).norm(), kTranslationTolerance_mm);
    }
  }
}

TEST(BoardPoseFromBearings, RefusesCollinearCornersAndTooFewRows) {
  RowMatrixX2d line(6, 2);
  RowMatrixX3d d(6, 3);
  for (int i = 0; i < 6; ++i) {
    line.row(i) << 30.0 * i, 0.0;
    d.row(i) = Eigen::Vector3d(30.0 * i, 0.0, 500.0).normalized().transpose();
  }
  EXPECT_FALSE(BoardPoseFromBearings(line, d).has_value());
  EXPECT_FALSE(BoardPoseFromBearings(line.topRows(3), d.topRows(3)).has_value());
}

}  // namespace
}  // namespace omnipolar
