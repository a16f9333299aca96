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
  return std::acos(std::clamp(((A.transpose() * B).trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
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

struct PathResult {
  double recall = 0.0, rotation_deg = 0.0, direction_deg = 0.0;
  int iterations = 0;
};

PathResult RunPath(const SyntheticScene& scene, const Camera& cam, const Motion& truth,
                   RansacOptions options) {
  const std::optional<RobustEssential> r =
      EstimateEssentialRansac(scene.u1, scene.u2, cam, cam, options);
  if (!r) return {};
  int true_positive = 0, true_inliers = 0;
  for (Eigen::Index i = 0; i < scene.inlier.size(); ++i) {
    true_inliers += scene.inlier(i);
    true_positive += scene.inlier(i) && r->inliers[i];
  }
  return {static_cast<double>(true_positive) / true_inliers, RotationErrorDeg(r->motion.R, truth.R),
          AngleDeg(r->motion.t, truth.t), r->iterations};
}

// The bench's setting (50 % outliers, 0.5 px, the paper's camera) with fewer pairs: the 5-point
// path (with and without the SPRT) must find what the 8-point path finds, as accurately, in
// about 8x fewer samples (0.5^-5 against 0.5^-8).
TEST(EstimateEssentialRansac, FivePointPathMatchesTheEightPointPathAtHalfOutliers) {
  const Camera cam = testing::PaperHyperbolic();
  const Motion truth = TestMotion();
  constexpr int kScenes = 6;
  double recall[3] = {}, rotation[3] = {}, direction[3] = {};
  int iterations[3] = {};
  for (int scene_index = 0; scene_index < kScenes; ++scene_index) {
    SceneOptions scene_options;
    scene_options.num_points = 600;
    scene_options.noise_px = 0.5;
    scene_options.outlier_fraction = 0.5;
    scene_options.seed = testing::SeedFromTestName() + scene_index;
    scene_options.image_width_px = scene_options.image_height_px = 1024;
    const SyntheticScene scene = MakeSyntheticScene(cam, cam, truth, scene_options);
    RansacOptions eight, five, five_no_sprt;
    eight.solver = MinimalSolver::kEightPoint, eight.sequential_test = false;
    five.solver = five_no_sprt.solver = MinimalSolver::kFivePoint;
    five.sequential_test = true, five_no_sprt.sequential_test = false;
    int path = 0;
    for (RansacOptions options : {eight, five, five_no_sprt}) {
      options.seed = scene_options.seed;
      const PathResult r = RunPath(scene, cam, truth, options);
      SCOPED_TRACE("path " + std::to_string(path) + ", scene seed " +
                   std::to_string(scene_options.seed));
      // 0.5 px noise against a 2 px threshold on the larger of two distances.
      EXPECT_GE(r.recall, 0.98);
      EXPECT_LT(r.rotation_deg, 0.5);
      EXPECT_LT(r.direction_deg, 2.0);
      recall[path] += r.recall / kScenes, rotation[path] += r.rotation_deg / kScenes;
      direction[path] += r.direction_deg / kScenes, iterations[path] += r.iterations;
      ++path;
    }
  }
  for (int path : {1, 2}) {
    SCOPED_TRACE("path " + std::to_string(path));
    // Same accuracy: the local optimisation and the final fit are common to both paths, so
    // the means over the scenes agree to a fraction of their size (noise-level differences).
    EXPECT_GE(recall[path], recall[0] - 0.01);
    EXPECT_LT(rotation[path], 1.5 * rotation[0] + 0.02);
    EXPECT_LT(direction[path], 1.5 * direction[0] + 0.1);
    // 0.999 confidence at ~50 % inliers: ~220 samples against ~1770.
    EXPECT_LT(iterations[path], iterations[0] / 4);
  }
  std::printf(
      "8pt / 5pt+SPRT / 5pt: recall %.4f %.4f %.4f, rotation %.4f %.4f %.4f deg, "
      "samples %d %d %d\n",
      recall[0], recall[1], recall[2], rotation[0], rotation[1], rotation[2], iterations[0],
      iterations[1], iterations[2]);
}

// The SPRT's random visiting order must not depend on how the caller sorts the pairs.
TEST(EstimateEssentialRansac, SprtDoesNotMindInliersListedFirst) {
  const Camera cam = testing::PaperHyperbolic();
  SceneOptions scene_options;
  scene_options.num_points = 400;
  scene_options.noise_px = 0.5;
  scene_options.outlier_fraction = 0.5;
  scene_options.seed = testing::SeedFromTestName();
  scene_options.image_width_px = scene_options.image_height_px = 1024;
  SyntheticScene scene = MakeSyntheticScene(cam, cam, TestMotion(), scene_options);
  // Stable partition: inliers first, then outliers.
  std::vector<Eigen::Index> rows;
  for (int pass : {1, 0}) {
    for (Eigen::Index i = 0; i < scene.inlier.size(); ++i) {
      if (scene.inlier(i) == pass) rows.push_back(i);
    }
  }
  SyntheticScene sorted = scene;
  for (size_t k = 0; k < rows.size(); ++k) {
    sorted.u1.row(k) = scene.u1.row(rows[k]), sorted.u2.row(k) = scene.u2.row(rows[k]);
    sorted.inlier(k) = scene.inlier(rows[k]);
  }
  RansacOptions options;
  options.solver = MinimalSolver::kFivePoint, options.sequential_test = true;
  options.seed = 11;
  const PathResult r = RunPath(sorted, cam, TestMotion(), options);
  EXPECT_GE(r.recall, 0.98) << "seed " << scene_options.seed;
  EXPECT_LT(r.rotation_deg, 0.5);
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
  RowMatrixX2d seven = RowMatrixX2d::Constant(7, 2, 500.0),
               eight = RowMatrixX2d::Constant(8, 2, 500.0);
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
