#include "geometry/essential_normal_equations.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace omnipolar {
namespace {

struct Pairs {
  RowMatrixX3d x1, x2;
  Eigen::VectorXd weights;
};

// Directions on the whole sphere at lengths 0.1 .. 10 (rows need not be unit), weights 0.2 .. 5.
Pairs RandomPairs(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> log_length(std::log(0.1), std::log(10.0));
  std::uniform_real_distribution<double> weight(0.2, 5.0);
  Pairs p{RowMatrixX3d(n, 3), RowMatrixX3d(n, 3), Eigen::VectorXd(n)};
  for (int i = 0; i < n; ++i) {
    for (RowMatrixX3d* x : {&p.x1, &p.x2}) {
      const Eigen::Vector3d d(normal(rng), normal(rng), normal(rng));
      x->row(i) = (std::exp(log_length(rng)) * d.normalized()).transpose();
    }
    p.weights(i) = weight(rng);
  }
  return p;
}

// A^T A from the rows themselves in long double, and the sums of the terms' magnitudes.
void Reference(const Pairs& p, bool weighted, Eigen::Matrix<long double, 9, 9>* exact,
               Eigen::Matrix<long double, 9, 9>* magnitude) {
  exact->setZero();
  magnitude->setZero();
  for (Eigen::Index i = 0; i < p.x1.rows(); ++i) {
    const Eigen::Matrix<long double, 3, 1> a = p.x1.row(i).transpose().cast<long double>();
    const Eigen::Matrix<long double, 3, 1> b = p.x2.row(i).transpose().cast<long double>();
    const long double w = weighted ? static_cast<long double>(p.weights(i)) : 1.0L;
    Eigen::Matrix<long double, 9, 1> row;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) row(3 * r + c) = w * b(r) * a(c) / (a.norm() * b.norm());
    }
    *exact += row * row.transpose();
    *magnitude += (row * row.transpose()).cwiseAbs();
  }
}

// Every build the CPU runs, weighted and not, at sizes that fill one short block, leave a
// ragged last block, or span many: within the header's first-order bound of the exact sums.
TEST(EssentialNormalEquations, EveryLevelIsWithinItsRoundingBoundOfALongDoubleReference) {
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  for (int n : {8, 9, 31, 32, 33, 100, 1000}) {
    const Pairs p = RandomPairs(n, 1000 + n);
    for (bool weighted : {false, true}) {
      Eigen::Matrix<long double, 9, 9> exact, magnitude;
      Reference(p, weighted, &exact, &magnitude);
      const double bound = (n / 2.0 + 12.0) * kEps;
      for (SimdLevel level : SupportedSimdLevels()) {
        const Eigen::Matrix<double, 9, 9> AtA =
            EssentialNormalEquations(p.x1, p.x2, weighted ? p.weights.data() : nullptr, level);
        double worst = 0.0;  // the largest error, in units of its entry's bound
        for (int r = 0; r < 9; ++r) {
          for (int c = 0; c < 9; ++c) {
            const long double error = std::abs(static_cast<long double>(AtA(r, c)) - exact(r, c));
            worst = std::max(worst, static_cast<double>(error / (bound * magnitude(r, c))));
          }
        }
        EXPECT_LE(worst, 1.0) << "N = " << n << (weighted ? ", weighted" : "") << ", level "
                              << SimdLevelName(level) << ", seed " << 1000 + n;
      }
    }
  }
}

// The dispatched call runs one of the builds: its result is one of theirs, bit for bit.
TEST(EssentialNormalEquations, TheDispatchedCallIsOneOfTheBuilds) {
  const Pairs p = RandomPairs(200, 7);
  const Eigen::Matrix<double, 9, 9> chosen = EssentialNormalEquations(p.x1, p.x2, nullptr);
  bool matched = false;
  for (SimdLevel level : SupportedSimdLevels()) {
    matched |= chosen == EssentialNormalEquations(p.x1, p.x2, nullptr, level);
  }
  EXPECT_TRUE(matched);
}

TEST(EssentialNormalEquations, ALevelTheCpuLacksIsAnError) {
  const Pairs p = RandomPairs(8, 3);
  for (SimdLevel level : {SimdLevel::kAvx2, SimdLevel::kAvx512, SimdLevel::kNeon}) {
    if (CpuSupports(level)) continue;
    EXPECT_THROW(EssentialNormalEquations(p.x1, p.x2, nullptr, level), std::invalid_argument)
        << SimdLevelName(level);
  }
}

TEST(EssentialNormalEquations, AZeroOrNonFinitePairIsNamed) {
  Pairs p = RandomPairs(12, 5);
  p.x2.row(4).setZero();
  for (SimdLevel level : SupportedSimdLevels()) {
    try {
      EssentialNormalEquations(p.x1, p.x2, nullptr, level);
      ADD_FAILURE() << "no error for a zero row, level " << SimdLevelName(level);
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("point pair 4"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace omnipolar
