// One Levenberg-Marquardt fit of the motion (R on SO(3), unit t on the sphere) to a subset of the
// pairs, with what RefineMotion needs from it: the leverages of its pairs (for the inlier
// selection) and the Gauss-Newton covariance. Internal to refine_motion.cc.
#pragma once

#include <ceres/problem.h>
#include <ceres/solver.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <utility>
#include <vector>

#include "geometry/essential.h"
#include "pipeline/refine_motion.h"
#include "pipeline/refine_sampson.h"

namespace omnipolar {

using BearingPairs = std::vector<std::pair<BearingObservation, BearingObservation>>;

inline constexpr int kMotionDof = 5;  // 3 rotation + 2 translation direction

// The problem keeps pointers to the parameters, so a fit stays where it was made.
class MotionFit {
 public:
  // Fits from `start` over pairs[used[k]], with the options' loss and iteration cap.
  MotionFit(const Motion& start, const BearingPairs& pairs, std::vector<int> used,
            const RefineOptions& options);
  MotionFit(const MotionFit&) = delete;
  MotionFit& operator=(const MotionFit&) = delete;

  Motion motion() const;
  const ceres::Solver::Summary& summary() const { return summary_; }
  const std::vector<int>& used() const { return used_; }

  // Leverage of each used pair (in the order of used()): h = w j^T (J^T W J)^-1 j, j the pair's
  // residual gradient on the tangent space and w = rho'(r^2) its weight under the loss.
  // `residuals_px` holds the residual of every pair (indexed like `pairs`).
  Eigen::VectorXd Leverage(const Eigen::VectorXd& residuals_px);

  // (J^T J)^-1 (px^-2, the loss applied) on (omega, B^T dt) at the solution, and the basis B
  // (3x2, orthonormal, orthogonal to t). False when J^T J is singular.
  bool Covariance(Eigen::Matrix<double, kMotionDof, kMotionDof>* covariance,
                  Eigen::Matrix<double, 3, 2>* basis);

 private:
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
  std::vector<int> used_;
  RefineOptions options_;
  ceres::Problem problem_;
  ceres::Solver::Summary summary_;
};

}  // namespace omnipolar
