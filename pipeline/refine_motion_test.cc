#include "pipeline/refine_motion.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "geometry/synthetic_scene.h"
#include "geometry/test_cameras.h"
#include "pipeline/refine_sampson.h"

namespace omnipolar {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

Motion UnitMotion() {
  return Motion{testing::RotationAbout({0.1, -0.2, 1.0}, 0.3),
                Eigen::Vector3d(300, 80, 30).normalized()};
}

double RotationErrorDeg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return kDegPerRad * Eigen::AngleAxisd(A * B.transpose()).angle();
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return kDegPerRad * std::atan2(a.cross(b).norm(), a.dot(b));
}

SyntheticScene ExactScene(const Camera& cam1, const Camera& cam2, int n, std::uint64_t seed) {
  SceneOptions options;
  options.num_points = n;
  options.seed = seed;
  Motion motion = UnitMotion();
  motion.t *= 300.0;  // a 300 mm baseline for points 1..5 m away
  return MakeSyntheticScene(cam1, cam2, motion, options);
}

// Gaussian noise on every coordinate, redrawn for the rare pixel it pushes off the mirror.
RowMatrixX2d AddNoise(const RowMatrixX2d& u, const Camera& cam, double sigma_px,
                      std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, sigma_px);
  RowMatrixX2d out = u;
  for (Eigen::Index i = 0; i < u.rows(); ++i) {
    do {
      out.row(i) = u.row(i) + Eigen::RowVector2d(noise(*rng), noise(*rng));
    } while (!ObserveBearing(cam, out.row(i).transpose()));
  }
  return out;
}

Motion Perturbed(const Motion& m, double rotation_deg, double translation_deg) {
  const Eigen::Matrix3d dR = testing::RotationAbout({0.3, 1.0, -0.5}, rotation_deg / kDegPerRad);
  const Eigen::Vector3d axis = m.t.cross(Eigen::Vector3d(0.2, -0.4, 1.0)).normalized();
  return Motion{dR * m.R, testing::RotationAbout(axis, translation_deg / kDegPerRad) * m.t};
}

// The error of an estimate in the covariance's coordinates at the truth: omega with
// R_est = exp(omega) R, and the translation step in the truth's tangent basis.
Eigen::Matrix<double, 5, 1> ErrorVector(const RefinedMotion& r, const Motion& truth,
                                        Eigen::Matrix<double, 3, 2>* basis_at_truth) {
  // Any orthonormal basis of the tangent plane at the truth will do; this one is not Ceres'.
  const Eigen::Vector3d a = truth.t.unitOrthogonal();
  *basis_at_truth << a, truth.t.cross(a);
  const Eigen::AngleAxisd aa(r.motion.R * truth.R.transpose());
  Eigen::Matrix<double, 5, 1> e;
  e << aa.angle() * aa.axis(), basis_at_truth->transpose() * (r.motion.t - truth.t);
  return e;
}

struct CameraPair {
  ModelId id1, id2;
};
constexpr CameraPair kPairs[] = {{ModelId::kHyperbolic, ModelId::kHyperbolic},
                                 {ModelId::kParabolic, ModelId::kParabolic},
                                 {ModelId::kElliptic, ModelId::kElliptic},
                                 {ModelId::kHyperbolic, ModelId::kParabolic}};

std::string Name(const Camera& a, const Camera& b) {
  return std::string(a.model_name()) + " -> " + std::string(b.model_name());
}

TEST(RefineMotion, ConvergesToTheTruthOnExactData) {
  for (const auto& [id1, id2] : kPairs) {
    const Camera cam1 = testing::TestCamera(id1), cam2 = testing::TestCamera(id2);
    const std::uint64_t seed = testing::SeedFromTestName() + static_cast<int>(id1);
    SCOPED_TRACE(Name(cam1, cam2) + ", seed " + std::to_string(seed));
    const SyntheticScene scene = ExactScene(cam1, cam2, 60, seed);
    const Motion truth = UnitMotion();
    // 3 deg and 8 deg off: farther than any robust estimate at sub-pixel noise lands.
    const RefinedMotion r =
        RefineMotion(Perturbed(truth, 3.0, 8.0), scene.u1, scene.u2, cam1, cam2);
    EXPECT_TRUE(r.converged);
    // Exact pixels: the minimum is the truth, reached to the solver's tolerances.
    EXPECT_LT(RotationErrorDeg(r.motion.R, truth.R), 1e-7);
    EXPECT_LT(AngleDeg(r.motion.t, truth.t), 1e-7);
    EXPECT_LT(r.residuals_px.cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_NEAR(r.motion.t.norm(), 1.0, 1e-12);
    EXPECT_LT((r.E - r.motion.R * Skew(r.motion.t)).norm(), 1e-15);
    EXPECT_GT(r.iterations, 0);
    const Eigen::Matrix<double, 3, 2>& B = r.translation_basis;
    EXPECT_LT((B.transpose() * B - Eigen::Matrix2d::Identity()).norm(), 1e-12);
    EXPECT_LT((B.transpose() * r.motion.t).norm(), 1e-12);
  }
}

// 500 noisy copies of one scene (100 pairs, 0.5 px): (a) the cost at the minimum follows
// chi^2 with N - 5 dof, (b) the predicted covariance (with the known sigma) matches the spread
// of the errors, (c) sigma estimated from the residuals is the true one.
TEST(RefineMotion, CostAndCovarianceMatchTheNoise) {
  constexpr int kTrials = 500, kPoints = 100;
  constexpr double kSigmaPx = 0.5;
  for (const auto& [id1, id2] : {kPairs[0], kPairs[1]}) {
    const Camera cam1 = testing::TestCamera(id1), cam2 = testing::TestCamera(id2);
    const std::uint64_t seed = testing::SeedFromTestName() + static_cast<int>(id1);
    SCOPED_TRACE(Name(cam1, cam2) + ", seed " + std::to_string(seed));
    const SyntheticScene scene = ExactScene(cam1, cam2, kPoints, seed);
    const Motion truth = UnitMotion();
    std::mt19937_64 rng(seed);
    RefineOptions known;
    known.sigma_px = kSigmaPx;
    double chi2_sum = 0, nees_sum = 0, rot_sq = 0, rot_pred = 0, trans_sq = 0, trans_pred = 0,
           sigma_sum = 0;
    for (int trial = 0; trial < kTrials; ++trial) {
      const RowMatrixX2d u1 = AddNoise(scene.u1_true, cam1, kSigmaPx, &rng);
      const RowMatrixX2d u2 = AddNoise(scene.u2_true, cam2, kSigmaPx, &rng);
      const RefinedMotion r = RefineMotion(truth, u1, u2, cam1, cam2, known);
      ASSERT_TRUE(r.converged) << "trial " << trial;
      chi2_sum += r.residuals_px.squaredNorm() / (kSigmaPx * kSigmaPx);
      Eigen::Matrix<double, 3, 2> basis;
      const Eigen::Matrix<double, 5, 1> e = ErrorVector(r, truth, &basis);
      // The covariance's translation block is in the solution's basis; turn it to the truth's.
      Eigen::Matrix<double, 5, 5> to_truth = Eigen::Matrix<double, 5, 5>::Identity();
      to_truth.bottomRightCorner<2, 2>() = basis.transpose() * r.translation_basis;
      const Eigen::Matrix<double, 5, 5> C = to_truth * r.covariance * to_truth.transpose();
      ASSERT_TRUE(C.allFinite());
      nees_sum += e.dot(C.ldlt().solve(e));
      rot_sq += e.head<3>().squaredNorm();
      rot_pred += std::pow(r.sigma_rotation_deg / kDegPerRad, 2);
      trans_sq += e.tail<2>().squaredNorm();
      trans_pred += std::pow(r.sigma_translation_deg / kDegPerRad, 2);
      sigma_sum += RefineMotion(truth, u1, u2, cam1, cam2).sigma_px;
    }
    // (a) chi^2(95) has mean 95 and sd sqrt(190); the mean of 500 has sd 0.62: 2.5 is 4 sd
    // (the first-order error adds a bias far below that at 0.5 px).
    EXPECT_NEAR(chi2_sum / kTrials, kPoints - 5, 2.5);
    // (b) e^T C^-1 e is chi^2(5) when C is right: mean 5, sd of the mean sqrt(10 / 500) = 0.14.
    EXPECT_NEAR(nees_sum / kTrials, 5.0, 0.6);
    // Per block, the RMS error against the predicted RMS. The mean square of 500 trials has a
    // relative sd of sqrt(2 / 500) = 6 % at worst (one dominant direction), its root 3 %: 12 %
    // is 4 sd. (At 200 trials the parabolic translation block drew 1.16 and was 1.02 at 1000.)
    EXPECT_NEAR(std::sqrt(rot_sq / rot_pred), 1.0, 0.12);
    EXPECT_NEAR(std::sqrt(trans_sq / trans_pred), 1.0, 0.12);
    // (c) unbiased s^2 over 95 dof: s has ~7 % sd per trial, 0.3 % over 500.
    EXPECT_NEAR(sigma_sum / kTrials, kSigmaPx, 0.02 * kSigmaPx);
  }
}

// A few gross outliers among 100 pairs (u2 moved 20..40 px, kept where that puts it >= 10 px off
// the epipolar constraint: a move along the conic is no outlier): a robust loss keeps the
// answer of the clean pairs, plain least squares does not.
TEST(RefineMotion, RobustLossKeepsItsAnswerWithAFewOutliers) {
  const Camera cam = testing::PaperHyperbolic();
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  constexpr int kInliers = 100, kOutliers = 6;
  constexpr double kOutlierPx = 10.0;
  const SyntheticScene scene = ExactScene(cam, cam, kInliers + kOutliers, seed);
  const Motion truth = UnitMotion();
  std::mt19937_64 rng(seed);
  RowMatrixX2d u1 = AddNoise(scene.u1_true, cam, 0.5, &rng);
  RowMatrixX2d u2 = AddNoise(scene.u2_true, cam, 0.5, &rng);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), size(20, 40);
  for (int i = kInliers; i < kInliers + kOutliers; ++i) {
    const auto o1 = ObserveBearing(cam, u1.row(i).transpose());
    for (;;) {
      const double a = angle(rng), s = size(rng);
      const Eigen::RowVector2d moved = u2.row(i) + s * Eigen::RowVector2d(std::cos(a), std::sin(a));
      const auto o2 = ObserveBearing(cam, moved.transpose());
      if (o2 && std::abs(SampsonErrorPx<double>(truth.R, truth.t, *o1, *o2)) > kOutlierPx) {
        u2.row(i) = moved;
        break;
      }
    }
  }
  const Motion start = Perturbed(truth, 0.3, 1.0);  // where a robust E would start it
  RefineOptions options;
  options.sigma_px = 0.5;
  options.loss_scale_px = 1.0;  // 2 sigma
  // The shift, in sigmas, that the outliers cause: the answer on all pairs against the answer
  // of the same loss on the clean pairs alone (a robust loss reweights the inliers too).
  const auto shift = [&](RefineLoss loss, RefinedMotion* all) {
    options.loss = loss;
    const RefinedMotion clean =
        RefineMotion(start, u1.topRows(kInliers), u2.topRows(kInliers), cam, cam, options);
    *all = RefineMotion(start, u1, u2, cam, cam, options);
    EXPECT_TRUE(clean.converged && all->converged);
    return std::max(RotationErrorDeg(all->motion.R, clean.motion.R) / clean.sigma_rotation_deg,
                    AngleDeg(all->motion.t, clean.motion.t) / clean.sigma_translation_deg);
  };
  RefinedMotion plain, huber, cauchy;
  const double plain_shift = shift(RefineLoss::kNone, &plain);
  const double huber_shift = shift(RefineLoss::kHuber, &huber);
  const double cauchy_shift = shift(RefineLoss::kCauchy, &cauchy);
  SCOPED_TRACE("shift in sigmas: none " + std::to_string(plain_shift) + ", huber " +
               std::to_string(huber_shift) + ", cauchy " + std::to_string(cauchy_shift));
  // Without a loss six >= 10 px residuals move the answer by several of its sigmas: the test
  // has teeth.
  EXPECT_GT(plain_shift, 3.0);
  // Huber bounds each outlier's pull to that of a 1 px (2 sigma) residual; with a leverage of
  // ~5 / N = 0.05 one moves the answer by ~2 sqrt(0.05) = 0.45 sigma, six at random ~1.1.
  EXPECT_LT(huber_shift, 2.0);
  // Cauchy's pull falls as 1/r: past 10 px each outlier pulls a tenth as hard, six ~0.1 sigma.
  EXPECT_LT(cauchy_shift, 0.3);
  for (const RefinedMotion* r : {&huber, &cauchy}) {
    for (int i = kInliers; i < kInliers + kOutliers; ++i) {
      EXPECT_GT(std::abs(r->residuals_px(i)), kOutlierPx - 2.0) << "outlier " << i;
    }
  }
  // The robust sigma estimate ignores the outliers (0.5 px within its ~10 % spread at N = 106).
  options.sigma_px.reset();
  EXPECT_NEAR(RefineMotion(start, u1, u2, cam, cam, options).sigma_px, 0.5, 0.1);
}

// Inlier selection from a contaminated start: every outlier (>= 4 px off the constraint at the
// truth, 8 sigma) flagged as an inlier and five true inliers flagged out. The selection drops
// the outliers by their leave-one-out residuals and takes the missed inliers back.
TEST(RefineMotion, InlierSelectionDropsOutliersAndTakesMissedInliersBack) {
  for (const auto& [id1, id2] : {kPairs[0], kPairs[3]}) {
    const Camera cam1 = testing::TestCamera(id1), cam2 = testing::TestCamera(id2);
    const std::uint64_t seed = testing::SeedFromTestName() + static_cast<int>(id2);
    SCOPED_TRACE(Name(cam1, cam2) + ", seed " + std::to_string(seed));
    constexpr int kInliers = 120, kOutliers = 12;
    const SyntheticScene scene = ExactScene(cam1, cam2, kInliers + kOutliers, seed);
    const Motion truth = UnitMotion();
    std::mt19937_64 rng(seed);
    RowMatrixX2d u1 = AddNoise(scene.u1_true, cam1, 0.5, &rng);
    RowMatrixX2d u2 = AddNoise(scene.u2_true, cam2, 0.5, &rng);
    std::uniform_real_distribution<double> angle(0, 2 * M_PI), size(5, 30);
    for (int i = kInliers; i < kInliers + kOutliers; ++i) {
      const auto o1 = ObserveBearing(cam1, u1.row(i).transpose());
      for (;;) {
        const double a = angle(rng), s = size(rng);
        const Eigen::RowVector2d moved =
            u2.row(i) + s * Eigen::RowVector2d(std::cos(a), std::sin(a));
        const auto o2 = ObserveBearing(cam2, moved.transpose());
        if (o2 && std::abs(SampsonErrorPx<double>(truth.R, truth.t, *o1, *o2)) > 4.0) {
          u2.row(i) = moved;
          break;
        }
      }
    }
    std::vector<bool> start_inliers(kInliers + kOutliers, true);
    for (int i = 0; i < 5; ++i) start_inliers[7 * i] = false;
    RefineOptions options;
    options.inlier_threshold_sigma = 3.0;
    const Motion start = Perturbed(truth, 0.3, 1.0);
    const RefinedMotion r = RefineMotion(start, u1, u2, cam1, cam2, options, &start_inliers);
    EXPECT_TRUE(r.converged);
    EXPECT_GT(r.selection_rounds, 1);
    for (int i = kInliers; i < kInliers + kOutliers; ++i) {
      EXPECT_FALSE(r.inliers[i]) << "outlier " << i;
    }
    int kept = 0, back = 0;
    for (int i = 0; i < kInliers; ++i) kept += r.inliers[i];
    for (int i = 0; i < 5; ++i) back += r.inliers[7 * i];
    // An inlier is past 3 sigma with probability 0.27 %: of 120, two lost is already unlikely.
    EXPECT_GE(kept, kInliers - 2);
    EXPECT_GE(back, 4);
    EXPECT_EQ(r.num_inliers, kept);
    double leverage_sum = 0;
    for (int i = 0; i < r.leverage.size(); ++i) {
      leverage_sum += r.leverage(i);
      if (!r.inliers[i]) {
        EXPECT_EQ(r.leverage(i), 0.0);
      }
    }
    // The hat matrix of a rank-5 fit has trace 5.
    EXPECT_NEAR(leverage_sum, 5.0, 1e-6);
    // The answer is the clean pairs' answer (same pairs when the selection got them all).
    RefineOptions plain;
    const RefinedMotion clean =
        RefineMotion(start, u1.topRows(kInliers), u2.topRows(kInliers), cam1, cam2, plain);
    EXPECT_LT(RotationErrorDeg(r.motion.R, clean.motion.R), 0.5 * clean.sigma_rotation_deg);
    EXPECT_LT(AngleDeg(r.motion.t, clean.motion.t), 0.5 * clean.sigma_translation_deg);
    // Without selection the flagged outliers stay in and pull.
    const RefinedMotion stuck = RefineMotion(start, u1, u2, cam1, cam2, plain, &start_inliers);
    EXPECT_EQ(stuck.selection_rounds, 0);
    EXPECT_EQ(stuck.num_inliers, kInliers + kOutliers - 5);
    EXPECT_GT(std::max(RotationErrorDeg(stuck.motion.R, clean.motion.R) / clean.sigma_rotation_deg,
                       AngleDeg(stuck.motion.t, clean.motion.t) / clean.sigma_translation_deg),
              2.0);
  }
}

TEST(RefineMotion, RejectsBadInput) {
  const Camera cam = testing::PaperHyperbolic();
  const SyntheticScene scene = ExactScene(cam, cam, 20, 1);
  const Motion truth = UnitMotion();
  const auto throws = [&](const Motion& m, const RowMatrixX2d& u1, const RowMatrixX2d& u2,
                          const RefineOptions& options, const std::string& says) {
    try {
      RefineMotion(m, u1, u2, cam, cam, options);
      ADD_FAILURE() << "no throw, expected: " << says;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  const RefineOptions ok;
  throws(truth, scene.u1, scene.u2.topRows(19), ok, "same number of rows, got 20 and 19");
  throws(truth, scene.u1.topRows(4), scene.u2.topRows(4), ok, ">= 5 pairs");
  RowMatrixX2d nan = scene.u1;
  nan(3, 1) = std::nan("");
  throws(truth, nan, scene.u2, ok, "u1 must be finite");
  RowMatrixX2d off = scene.u2;
  off.row(7) << -4000.0, 10.0;
  throws(truth, scene.u1, off, ok, "u2[7]");
  throws(Motion{truth.R, 300.0 * truth.t}, scene.u1, scene.u2, ok, "t must be a unit vector");
  throws(Motion{truth.R, Eigen::Vector3d(std::nan(""), 0, 1)}, scene.u1, scene.u2, ok,
         "t must be finite");
  throws(Motion{2.0 * truth.R, truth.t}, scene.u1, scene.u2, ok, "R");
  RefineOptions bad;
  bad.loss_scale_px = 0.0;
  throws(truth, scene.u1, scene.u2, bad, "loss_scale_px");
  bad = RefineOptions{};
  bad.sigma_px = -1.0;
  throws(truth, scene.u1, scene.u2, bad, "sigma_px");
  bad = RefineOptions{};
  bad.max_iterations = 0;
  throws(truth, scene.u1, scene.u2, bad, "max_iterations");
  bad = RefineOptions{};
  bad.inlier_threshold_sigma = 0.0;
  throws(truth, scene.u1, scene.u2, bad, "inlier_threshold_sigma");
  std::vector<bool> short_mask(19, true), few(20, false);
  for (int i = 0; i < 4; ++i) few[i] = true;
  EXPECT_THROW(RefineMotion(truth, scene.u1, scene.u2, cam, cam, ok, &short_mask),
               std::invalid_argument);
  EXPECT_THROW(RefineMotion(truth, scene.u1, scene.u2, cam, cam, ok, &few), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
