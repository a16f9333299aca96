#include "geometry/robust_essential.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/synthetic_scene.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

Motion TestMotion() {
  return Motion{testing::RotationAbout({0.1, -0.2, 1.0}, 0.3), Eigen::Vector3d(300, 80, 30)};
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

double RotationErrorDeg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return std::acos(std::clamp(((A.transpose() * B).trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 /
         M_PI;
}

// 40 % outliers and 0.5 px noise, for a pair of equal and a pair of different mirrors.
TEST(EstimateEssentialRansac, FindsTheMotionAndTheInliersAmongOutliers) {
  for (const auto& [id1, id2] : {std::pair{ModelId::kHyperbolic, ModelId::kHyperbolic},
                                 std::pair{ModelId::kParabolic, ModelId::kUnified}}) {
    const Camera cam1 = testing::TestCamera(id1), cam2 = testing::TestCamera(id2);
    SceneOptions scene_options;
    scene_options.num_points = 300;
    scene_options.noise_px = 0.5;
    scene_options.outlier_fraction = 0.4;
    scene_options.seed = testing::SeedFromTestName() + static_cast<int>(id2);
    scene_options.image_width_px = scene_options.image_height_px = 1024;
    const SyntheticScene scene = MakeSyntheticScene(cam1, cam2, TestMotion(), scene_options);
    RansacOptions options;
    options.threshold_px = 2.0;
    options.seed = 7;
    const std::optional<RobustEssential> r =
        EstimateEssentialRansac(scene.u1, scene.u2, cam1, cam2, options);
    ASSERT_TRUE(r.has_value()) << cam1.model_name() << " -> " << cam2.model_name();
    int true_positive = 0, false_positive = 0, true_inliers = 0;
    for (Eigen::Index i = 0; i < scene.inlier.size(); ++i) {
      true_inliers += scene.inlier(i);
      true_positive += scene.inlier(i) && r->inliers[i];
      false_positive += !scene.inlier(i) && r->inliers[i];
    }
    SCOPED_TRACE(std::string(cam1.model_name()) + " -> " + std::string(cam2.model_name()) +
                 ", seed " + std::to_string(scene_options.seed));
    // 0.5 px noise against a 2 px threshold on the larger of two distances: ~all inliers pass.
    EXPECT_GE(true_positive, 0.95 * true_inliers);
    // A random outlier lies within 2 px of both its conics only by chance.
    EXPECT_LE(false_positive, 0.05 * true_inliers);
    EXPECT_LT(RotationErrorDeg(r->motion.R, TestMotion().R), 0.5);
    EXPECT_LT(AngleDeg(r->motion.t, TestMotion().t), 2.0);
    EXPECT_GE(r->depth_votes, 0.9 * r->num_inliers);
    EXPECT_LT(r->iterations, options.max_iterations) << "did not terminate adaptively";
    for (Eigen::Index i = 0; i < scene.inlier.size(); ++i) {
      if (r->inliers[i]) {
        EXPECT_LT(r->residuals_px(i), options.threshold_px);
      }
    }
  }
}

TEST(EstimateEssentialRansac, SameSeedSameAnswer) {
  const Camera cam = testing::PaperHyperbolic();
  SceneOptions scene_options;
  scene_options.num_points = 100;
  scene_options.noise_px = 0.3;
  scene_options.outlier_fraction = 0.3;
  const SyntheticScene scene = MakeSyntheticScene(cam, cam, TestMotion(), scene_options);
  RansacOptions options;
  options.seed = 3;
  const auto a = EstimateEssentialRansac(scene.u1, scene.u2, cam, cam, options);
  const auto b = EstimateEssentialRansac(scene.u1, scene.u2, cam, cam, options);
  ASSERT_TRUE(a && b);
  EXPECT_EQ((a->E - b->E).norm(), 0.0);
  EXPECT_EQ(a->inliers, b->inliers);
}

TEST(EstimateEssentialRansac, RejectsBadInput) {
  const Camera cam = testing::PaperHyperbolic();
  RowMatrixX2d seven = RowMatrixX2d::Constant(7, 2, 500.0), eight = RowMatrixX2d::Constant(8, 2, 500.0);
  RansacOptions options;
  EXPECT_THROW(EstimateEssentialRansac(seven, seven, cam, cam, options), std::invalid_argument);
  EXPECT_THROW(EstimateEssentialRansac(eight, seven, cam, cam, options), std::invalid_argument);
  RowMatrixX2d with_nan = eight;
  with_nan(2, 0) = std::nan("");
  EXPECT_THROW(EstimateEssentialRansac(with_nan, eight, cam, cam, options), std::invalid_argument);
  options.threshold_px = -1.0;
  EXPECT_THROW(EstimateEssentialRansac(eight, eight, cam, cam, options), std::invalid_argument);
  // Pixels off the mirror cannot vote: nothing to estimate from.
  const RowMatrixX2d off = RowMatrixX2d::Constant(20, 2, 1e6);
  EXPECT_FALSE(EstimateEssentialRansac(off, off, cam, cam, RansacOptions{}).has_value());
}

}  // namespace
}  // namespace omnipolar
