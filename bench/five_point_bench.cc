// Time per call of the minimal solvers on random samples of rays on the whole sphere, one core:
// SolveFivePoint (5 pairs, up to 10 E) beside the linear 8-point TryEstimateEssential (8 pairs).
// Also how often the true E is among the 5-point solutions, and how many it returns; and the
// 8-point estimate's hot loop (EssentialNormalEquations) for each build this CPU runs, the
// portable baseline beside the SIMD ones, at 8, 30 and 1000 pairs.
//
//   cmake --build build/<dir> --target five_point_bench && taskset -c 0
//   build/<dir>/geometry/five_point_bench
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "geometry/essential.h"
#include "geometry/essential_normal_equations.h"
#include "geometry/five_point.h"

namespace {

using omnipolar::FivePointRows;
using omnipolar::RowMatrixX3d;

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
}

struct Problem {
  RowMatrixX3d x1, x2;  // 8 pairs; the 5-point solver takes the first 5
  Eigen::Matrix3d E;
};

Problem RandomProblem(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> depth(1.0, 10.0), angle(0.0, M_PI);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle(rng), RandomUnit(rng)).toRotationMatrix();
  const Eigen::Vector3d t = RandomUnit(rng);
  Problem p{RowMatrixX3d(8, 3), RowMatrixX3d(8, 3),
            omnipolar::EssentialFromMotion(R, t).normalized()};
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d X1 = depth(rng) * RandomUnit(rng);
    p.x1.row(i) = X1.normalized().transpose();
    p.x2.row(i) = (R * (X1 - t)).normalized().transpose();
  }
  return p;
}

// Best of 5 repeats of the mean time per call over all problems, in microseconds.
template <typename Solve>
double MicrosecondsPerCall(const std::vector<Problem>& problems, Solve solve) {
  double best = 1e30, sink = 0.0;
  for (int repeat = 0; repeat < 5; ++repeat) {
    const auto start = std::chrono::steady_clock::now();
    for (const Problem& p : problems) sink += solve(p);
    const std::chrono::duration<double, std::micro> elapsed =
        std::chrono::steady_clock::now() - start;
    best = std::min(best, elapsed.count() / problems.size());
  }
  if (sink == 42.0) std::puts("");  // keeps the calls from being optimised away
  return best;
}

// The same for one input called `calls` times (it stays in cache, as in a RANSAC loop).
template <typename Call>
double MicrosecondsPerRepeat(int calls, Call call) {
  double best = 1e30, sink = 0.0;
  for (int repeat = 0; repeat < 5; ++repeat) {
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) sink += call();
    const std::chrono::duration<double, std::micro> elapsed =
        std::chrono::steady_clock::now() - start;
    best = std::min(best, elapsed.count() / calls);
  }
  if (sink == 42.0) std::puts("");
  return best;
}

}  // namespace

int main() {
  std::mt19937_64 rng(1);
  std::vector<Problem> problems;
  for (int i = 0; i < 20000; ++i) problems.push_back(RandomProblem(rng));

  int found = 0, solutions = 0;
  for (const Problem& p : problems) {
    const omnipolar::FivePointSolutions s = omnipolar::SolveFivePoint(
        FivePointRows(p.x1.topRows<5>()), FivePointRows(p.x2.topRows<5>()));
    solutions += s.count;
    for (int k = 0; k < s.count; ++k) {
      if (std::min((s.E[k] - p.E).norm(), (s.E[k] + p.E).norm()) < 1e-8) {
        ++found;
        break;
      }
    }
  }
  const double five_us = MicrosecondsPerCall(problems, [](const Problem& p) {
    return omnipolar::SolveFivePoint(FivePointRows(p.x1.topRows<5>()),
                                     FivePointRows(p.x2.topRows<5>()))
        .count;
  });
  const double eight_us = MicrosecondsPerCall(problems, [](const Problem& p) {
    return (*omnipolar::TryEstimateEssential(p.x1, p.x2))(0, 0);
  });
  std::printf("minimal solvers, %zu random samples of rays on the whole sphere, noise-free\n",
              problems.size());
  std::printf("%-28s %8s %18s %14s\n", "", "us/call", "true E found (1e-8)", "E per call");
  std::printf("%-28s %8.2f %17.4f %14.2f\n", "SolveFivePoint (5 pairs)", five_us,
              static_cast<double>(found) / problems.size(),
              static_cast<double>(solutions) / problems.size());
  std::printf("%-28s %8.2f %17s %14.2f\n", "TryEstimateEssential (8)", eight_us, "-", 1.0);

  // The normal equations per build: rays of the first problems, stacked to N pairs.
  std::printf("\nEssentialNormalEquations per build, us/call (TryEstimateEssential takes %s)\n",
              std::string(omnipolar::SimdLevelName(omnipolar::ChooseSimdLevel(
                              {omnipolar::SimdLevel::kBaseline, omnipolar::SimdLevel::kAvx2})))
                  .c_str());
  std::printf("%-28s %8s %8s %8s\n", "build", "N = 8", "30", "1000");
  std::vector<RowMatrixX3d> x1s, x2s;
  for (int n : {8, 30, 1000}) {
    RowMatrixX3d x1(n, 3), x2(n, 3);
    for (int i = 0; i < n; ++i) {
      x1.row(i) = problems[i / 8].x1.row(i % 8);
      x2.row(i) = problems[i / 8].x2.row(i % 8);
    }
    x1s.push_back(x1);
    x2s.push_back(x2);
  }
  for (omnipolar::SimdLevel level : omnipolar::SupportedSimdLevels()) {
    std::printf("%-28s", std::string(omnipolar::SimdLevelName(level)).c_str());
    for (std::size_t k = 0; k < x1s.size(); ++k) {
      const RowMatrixX3d &x1 = x1s[k], &x2 = x2s[k];
      std::printf(" %8.3f", MicrosecondsPerRepeat(k == 2 ? 2000 : 20000, [&] {
                    return omnipolar::EssentialNormalEquations(x1, x2, nullptr, level)(0, 0);
                  }));
    }
    std::printf("\n");
  }
  return 0;
}
