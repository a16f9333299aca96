#include "geometry/essential.h"

#include <gtest/gtest.h>

#include "geometry/synthetic_scene.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

using testing::RotationAbout;

Motion TestMotion() {
  return Motion{RotationAbout({0.1, 0.2, 1.0}, 0.35), Eigen::Vector3d(300.0, 120.0, 40.0)};
}

double SignFreeDistance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  const Eigen::Matrix3d a = A.normalized(), b = B.normalized();
  return std::min((a - b).norm(), (a + b).norm());
}

RowMatrixX3d Bearings(const Camera& cam, const RowMatrixX2d& u) { return cam.Bearing(u); }

TEST(EssentialFromMotion, SatisfiesEpipolarConstraint) {
  const Motion motion = TestMotion();
  const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
  const Eigen::Vector3d X1(1000.0, -500.0, 200.0);
  const Eigen::Vector3d X2 = motion.R * (X1 - motion.t);
  EXPECT_NEAR(X2.dot(E * X1) / (X1.norm() * X2.norm() * E.norm()), 0.0, 1e-15);
}

TEST(EssentialFromMotion, ZeroTranslationIsAnError) {
  EXPECT_THROW(EssentialFromMotion(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()),
               std::invalid_argument);
}

// Every model pair: noise-free correspondences give E exactly (up to sign and scale).
TEST(EstimateEssential, ExactOnNoiseFreeDataForEveryModelPair) {
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      const Camera cam1 = testing::TestCamera(static_cast<ModelId>(i));
      const Camera cam2 = testing::TestCamera(static_cast<ModelId>(j));
      SceneOptions options;
      options.num_points = 40;
      options.seed = 17 * i + j;
      const SyntheticScene scene = MakeSyntheticScene(cam1, cam2, TestMotion(), options);
      const Eigen::Matrix3d E =
          EstimateEssential(Bearings(cam1, scene.u1), Bearings(cam2, scene.u2));
      const Eigen::Matrix3d E_true = EssentialFromMotion(scene.motion.R, scene.motion.t);
      EXPECT_LT(SignFreeDistance(E, E_true), 1e-9)
          << cam1.model_name() << " -> " << cam2.model_name();
      // Mirror points (not unit) give the same estimate: rows are normalised first.
      const Eigen::Matrix3d E_mirror =
          EstimateEssential(cam1.Backproject(scene.u1), cam2.Backproject(scene.u2));
      EXPECT_LT(SignFreeDistance(E_mirror, E_true), 1e-9);
    }
  }
}

TEST(EstimateEssential, NoiseGivesSmallError) {
  const Camera cam = testing::PaperHyperbolic();
  SceneOptions options;
  options.num_points = 200;
  options.noise_px = 0.5;
  options.seed = testing::SeedFromTestName();
  const SyntheticScene scene = MakeSyntheticScene(cam, cam, TestMotion(), options);
  const Eigen::Matrix3d E = EstimateEssential(Bearings(cam, scene.u1), Bearings(cam, scene.u2));
  // 0.5 px on a ~1300 px focal length is ~0.4 mrad per ray; E from 200 pairs is better than 1e-2.
  EXPECT_LT(SignFreeDistance(E, EssentialFromMotion(TestMotion().R, TestMotion().t)), 1e-2)
      << "seed " << options.seed;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(E);
  EXPECT_NEAR(svd.singularValues()(0), svd.singularValues()(1), 1e-12);
  EXPECT_NEAR(svd.singularValues()(2), 0.0, 1e-12);
}

TEST(EstimateEssential, RejectsBadInput) {
  RowMatrixX3d seven = RowMatrixX3d::Random(7, 3);
  EXPECT_THROW(EstimateEssential(seven, seven), std::invalid_argument);
  RowMatrixX3d eight = RowMatrixX3d::Random(8, 3);
  RowMatrixX3d nine = RowMatrixX3d::Random(9, 3);
  EXPECT_THROW(EstimateEssential(eight, nine), std::invalid_argument);
  RowMatrixX3d with_nan = eight;
  with_nan(3, 1) = std::nan("");
  EXPECT_THROW(EstimateEssential(with_nan, eight), std::invalid_argument);
}

TEST(EstimateEssential, PureRotationIsAnError) {
  const Camera cam = testing::PaperHyperbolic();
  SceneOptions options;
  options.num_points = 30;
  const Motion rotation_only{RotationAbout({0, 0, 1}, 0.3), Eigen::Vector3d::Zero()};
  const SyntheticScene scene = MakeSyntheticScene(cam, cam, rotation_only, options);
  try {
    EstimateEssential(Bearings(cam, scene.u1), Bearings(cam, scene.u2));
    ADD_FAILURE() << "pure rotation gave an essential matrix";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("baseline"), std::string::npos) << error.what();
  }
}

TEST(DecomposeEssential, TrueMotionIsOneOfFour) {
  const Motion motion = TestMotion();
  const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
  int found = 0;
  for (const Motion& candidate : DecomposeEssential(E)) {
    EXPECT_LT(SignFreeDistance(EssentialFromMotion(candidate.R, candidate.t), E), 1e-12);
    found += (candidate.R - motion.R).norm() < 1e-12 &&
             (candidate.t - motion.t.normalized()).norm() < 1e-12;
  }
  EXPECT_EQ(found, 1);
}

}  // namespace
}  // namespace omnipolar

namespace omnipolar {
namespace {

TEST(SelectMotion, MajorityOfPositiveDepthsFindsTheTrueMotion) {
  const Camera cam = testing::PaperHyperbolic();
  SceneOptions options;
  options.num_points = 50;
  options.noise_px = 0.3;
  options.outlier_fraction = 0.2;
  const Motion motion{testing::RotationAbout({0.1, 0.2, 1.0}, 0.35),
                      Eigen::Vector3d(300.0, 120.0, 40.0)};
  const SyntheticScene scene = MakeSyntheticScene(cam, cam, motion, options);
  const RowMatrixX3d b1 = cam.Bearing(scene.u1), b2 = cam.Bearing(scene.u2);
  int votes = 0;
  // -E is as good an essential matrix as E: the vote must not depend on the sign.
  for (double sign : {1.0, -1.0}) {
    const Motion chosen =
        SelectMotion(sign * EssentialFromMotion(motion.R, motion.t), b1, b2, &votes);
    EXPECT_LT((chosen.R - motion.R).norm(), 1e-9);
    EXPECT_LT((chosen.t - motion.t.normalized()).norm(), 1e-9);
    EXPECT_GE(votes, 0.7 * options.num_points);
  }
}

}  // namespace
}  // namespace omnipolar
