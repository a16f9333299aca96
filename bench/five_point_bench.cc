// Time per call of the minimal solvers on random samples of rays on the whole sphere, one core:
// SolveFivePoint (5 pairs, up to 10 E) beside the linear 8-point TryEstimateEssential (8 pairs).
// Also how often the true E is among the 5-point solutions, and how many it returns.
//
//   cmake --build build/<dir> --target five_point_bench && taskset -c 0
//   build/<dir>/geometry/five_point_bench
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include "geometry/essential.h"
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
  return 0;
}
