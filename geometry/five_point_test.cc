#include "geometry/five_point.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <chrono>
#include <cmath>
#include <random>

#include "geometry/essential.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

// Noise-free data in double precision: the solver's own rounding, amplified by the conditioning
// of the sample, is what is left. Typical errors are 1e-13..1e-11; 1e-8 leaves room for the
// worse-conditioned of random samples without hiding a wrong root or a wrong sign convention.
constexpr double kEssentialTolerance = 1e-8;
// Every returned E, right or not, lies in the null space of the 5 constraints (built that way)
// and is a root of the cubics: on unit rays and unit E the residuals are rounding-sized.
constexpr double kConstraintTolerance = 1e-10;
constexpr double kSingularTolerance = 1e-7;

struct Sample {
  FivePointRows x1, x2;
  Eigen::Matrix3d E;  // the true E, unit norm
};

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
}

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> angle(0.0, M_PI);
  return testing::RotationAbout(RandomUnit(rng), angle(rng));
}

// Points in every direction around camera 1 (half of them behind it, z < 0), 1 to 10 units
// away; camera 2 sits 0.2 to 2 units away with any orientation: X2 = R (X1 - t).
Sample RandomSample(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> depth(1.0, 10.0), baseline(0.2, 2.0);
  const Eigen::Matrix3d R = RandomRotation(rng);
  const Eigen::Vector3d t = baseline(rng) * RandomUnit(rng);
  Sample s;
  for (int i = 0; i < 5; ++i) {
    Eigen::Vector3d X1, X2;
    do {
      X1 = depth(rng) * RandomUnit(rng);
      X2 = R * (X1 - t);
    } while (X2.norm() < 0.5);  // not on top of camera 2
    s.x1.row(i) = X1.normalized().transpose();
    s.x2.row(i) = X2.normalized().transpose();
  }
  s.E = EssentialFromMotion(R, t).normalized();
  return s;
}

// Distance between two unit-norm essential matrices up to sign.
double Distance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return std::min((A - B).norm(), (A + B).norm());
}

double ClosestSolution(const FivePointSolutions& s, const Eigen::Matrix3d& E) {
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < s.count; ++k) best = std::min(best, Distance(s.E[k], E));
  return best;
}

TEST(SolveFivePoint, FindsTheTrueEssentialForRaysOnTheWholeSphere) {
  const std::uint64_t seed = testing::SeedFromTestName();
  std::mt19937_64 rng(seed);
  constexpr int kTrials = 2000;
  int behind = 0, worst_trial = -1;
  double worst = 0.0;
  std::vector<double> errors;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Sample s = RandomSample(rng);
    behind += (s.x1.col(2).array() < 0.0).count() + (s.x2.col(2).array() < 0.0).count();
    const FivePointSolutions solutions = SolveFivePoint(s.x1, s.x2);
    ASSERT_LE(solutions.count, 10);
    const double error = ClosestSolution(solutions, s.E);
    errors.push_back(error);
    if (!(error <= worst)) worst = error, worst_trial = trial;
  }
  std::sort(errors.begin(), errors.end());
  const int found = static_cast<int>(
      std::lower_bound(errors.begin(), errors.end(), kEssentialTolerance) - errors.begin());
  std::printf(
      "five-point, %d random samples: median error %.1e, 99th percentile %.1e, worst %.1e "
      "(trial %d), true E found to %.0e in %d\n",
      kTrials, errors[kTrials / 2], errors[kTrials * 99 / 100], worst, worst_trial,
      kEssentialTolerance, found);
  // The rays really cover both hemispheres.
  EXPECT_GT(behind, 0.4 * 2 * 5 * kTrials);
  EXPECT_LT(errors[kTrials * 99 / 100], kEssentialTolerance) << "seed " << seed;
  // Nistér's degree-10 polynomial loses a real root when several roots cluster: rounding turns
  // it into a complex pair (seen once in 2000 samples, ~1 in 20000 in the bench). A RANSAC
  // loop then misses that one sample; anything more frequent would be a bug.
  EXPECT_GE(found, kTrials - 3) << "seed " << seed;
}

TEST(SolveFivePoint, EverySolutionFitsTheSampleAndIsEssential) {
  const std::uint64_t seed = testing::SeedFromTestName();
  std::mt19937_64 rng(seed);
  int total = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Sample s = RandomSample(rng);
    const FivePointSolutions solutions = SolveFivePoint(s.x1, s.x2);
    total += solutions.count;
    // The roots of the real degree-10 polynomial that are not real come in conjugate pairs.
    EXPECT_EQ(solutions.count % 2, 0) << "seed " << seed << ", trial " << trial;
    for (int k = 0; k < solutions.count; ++k) {
      const Eigen::Matrix3d& E = solutions.E[k];
      SCOPED_TRACE("seed " + std::to_string(seed) + ", trial " + std::to_string(trial) +
                   ", solution " + std::to_string(k));
      EXPECT_NEAR(E.norm(), 1.0, 1e-12);
      for (int i = 0; i < 5; ++i) {
        EXPECT_LT(std::abs(s.x2.row(i).dot(E * s.x1.row(i).transpose())), kConstraintTolerance);
      }
      const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(E).singularValues();
      // Unit Frobenius norm with sigma = (s, s, 0): s = 1 / sqrt(2).
      EXPECT_NEAR(sv(0), M_SQRT1_2, kSingularTolerance);
      EXPECT_NEAR(sv(1), M_SQRT1_2, kSingularTolerance);
      EXPECT_LT(sv(2), kSingularTolerance);
      const Eigen::Matrix3d cubic = 2.0 * E * E.transpose() * E - (E * E.transpose()).trace() * E;
      EXPECT_LT(cubic.norm(), kSingularTolerance);
    }
  }
  // Nistér: generically 10 solutions, of which ~4 are real on random data.
  EXPECT_GT(total, 2 * 500);
}

TEST(SolveFivePoint, DoesNotDependOnTheLengthOfTheRays) {
  std::mt19937_64 rng(testing::SeedFromTestName());
  const Sample s = RandomSample(rng);
  FivePointRows x1 = s.x1, x2 = s.x2;
  for (int i = 0; i < 5; ++i) x1.row(i) *= 3.0 + i, x2.row(i) *= 0.01 * (i + 1);
  EXPECT_LT(ClosestSolution(SolveFivePoint(x1, x2), s.E), kEssentialTolerance);
}

TEST(SolveFivePoint, DegenerateSamplesGiveFewOrNoSolutionsAndNoGarbage) {
  std::mt19937_64 rng(testing::SeedFromTestName());
  const Sample s = RandomSample(rng);
  auto check_finite_essential = [](const FivePointSolutions& solutions, const char* what) {
    EXPECT_LE(solutions.count, 10) << what;
    for (int k = 0; k < solutions.count; ++k) {
      EXPECT_TRUE(solutions.E[k].allFinite()) << what;
      EXPECT_NEAR(solutions.E[k].norm(), 1.0, 1e-9) << what;
    }
  };
  // A repeated pair leaves 4 constraints: a 5-dim family, not a finite set.
  FivePointRows x1 = s.x1, x2 = s.x2;
  x1.row(4) = x1.row(3), x2.row(4) = x2.row(3);
  EXPECT_EQ(SolveFivePoint(x1, x2).count, 0);
  // All five pairs the same.
  x1.rowwise() = s.x1.row(0), x2.rowwise() = s.x2.row(0);
  EXPECT_EQ(SolveFivePoint(x1, x2).count, 0);
  // A pure rotation: every R [t]x fits, a continuum the solver must not report as garbage.
  const Eigen::Matrix3d R = RandomRotation(rng);
  x1 = s.x1;
  for (int i = 0; i < 5; ++i) x2.row(i) = (R * x1.row(i).transpose()).transpose();
  const FivePointSolutions rotation = SolveFivePoint(x1, x2);
  check_finite_essential(rotation, "pure rotation");
  // Whatever it returns has the right rotation factor (E = R [t]x for some t).
  for (int k = 0; k < rotation.count; ++k) {
    const Eigen::Matrix3d tx = R.transpose() * rotation.E[k];
    EXPECT_LT((tx + tx.transpose()).norm(), 1e-6) << "not R [t]x";
  }
  // Nearly repeated pairs (1e-9 rad apart), and a nearly pure rotation: no crash, finite.
  x1 = s.x1, x2 = s.x2;
  x1.row(4) = (s.x1.row(3) + 1e-9 * RandomUnit(rng).transpose()).normalized();
  x2.row(4) = (s.x2.row(3) + 1e-9 * RandomUnit(rng).transpose()).normalized();
  check_finite_essential(SolveFivePoint(x1, x2), "near-duplicate");
  for (int i = 0; i < 5; ++i) {
    x2.row(i) = (R * s.x1.row(i).transpose() + 1e-10 * RandomUnit(rng)).normalized().transpose();
  }
  check_finite_essential(SolveFivePoint(s.x1, x2), "near rotation");
}

TEST(FivePointEssentials, ChecksItsInput) {
  RowMatrixX3d four = RowMatrixX3d::Random(4, 3), five = RowMatrixX3d::Random(5, 3);
  EXPECT_THROW(FivePointEssentials(four, four), std::invalid_argument);
  EXPECT_THROW(FivePointEssentials(five, four), std::invalid_argument);
  RowMatrixX3d zero = five;
  zero.row(2).setZero();
  EXPECT_THROW(FivePointEssentials(zero, five), std::invalid_argument);
  RowMatrixX3d nan = five;
  nan(1, 1) = std::nan("");
  EXPECT_THROW(FivePointEssentials(five, nan), std::invalid_argument);
  std::mt19937_64 rng(testing::SeedFromTestName());
  const Sample s = RandomSample(rng);
  const std::vector<Eigen::Matrix3d> all = FivePointEssentials(s.x1, s.x2);
  EXPECT_EQ(static_cast<int>(all.size()), SolveFivePoint(s.x1, s.x2).count);
}

}  // namespace
}  // namespace omnipolar
