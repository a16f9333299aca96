#include "pipeline/refine_fit.h"

#include <ceres/autodiff_cost_function.h>
#include <ceres/covariance.h>
#include <ceres/crs_matrix.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>

#include <memory>

namespace omnipolar {
namespace {

struct SampsonCost {
  BearingObservation o1, o2;
  template <typename T>
  bool operator()(const T* q, const T* t, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> direction(t);
    residual[0] = SampsonErrorPx<T>(rotation.toRotationMatrix(), direction, o1, o2);
    return true;
  }
};

// A new loss (owned by the caller, or by the problem it is given to); null for least squares.
ceres::LossFunction* MakeLoss(const RefineOptions& options) {
  switch (options.loss) {
    case RefineLoss::kHuber: return new ceres::HuberLoss(options.loss_scale_px);
    case RefineLoss::kCauchy: return new ceres::CauchyLoss(options.loss_scale_px);
    case RefineLoss::kNone: break;
  }
  return nullptr;
}

}  // namespace

MotionFit::MotionFit(const Motion& start, const BearingPairs& pairs, std::vector<int> used,
                     const RefineOptions& options)
    : q_(start.R), t_(start.t.normalized()), used_(std::move(used)), options_(options) {
  for (const int i : used_) {
    problem_.AddResidualBlock(new ceres::AutoDiffCostFunction<SampsonCost, 1, 4, 3>(
                                  new SampsonCost{pairs[i].first, pairs[i].second}),
                              MakeLoss(options), q_.coeffs().data(), t_.data());
  }
  problem_.SetManifold(q_.coeffs().data(), new ceres::EigenQuaternionManifold);
  problem_.SetManifold(t_.data(), new ceres::SphereManifold<3>);
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  // The covariance is taken at the solution, so it has to be the minimum, not near it: the
  // default tolerances (1e-6 relative) stop while the motion still moves by ~1 % of its sigma.
  solver_options.function_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solve(solver_options, &problem_, &summary_);
}

Motion MotionFit::motion() const {
  return Motion{q_.normalized().toRotationMatrix(), t_.normalized()};
}

Eigen::VectorXd MotionFit::Leverage(const Eigen::VectorXd& residuals_px) {
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.apply_loss_function = false;
  ceres::CRSMatrix crs;  // rows in the order the pairs were added, columns on the tangent space
  problem_.Evaluate(evaluate, nullptr, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int k = crs.rows[row]; k < crs.rows[row + 1]; ++k) J(row, crs.cols[k]) = crs.values[k];
  }
  const std::unique_ptr<ceres::LossFunction> loss(MakeLoss(options_));
  Eigen::VectorXd w = Eigen::VectorXd::Ones(J.rows());
  for (Eigen::Index row = 0; loss && row < J.rows(); ++row) {
    const double r = residuals_px(used_[row]);
    double rho[3];
    loss->Evaluate(r * r, rho);
    w(row) = rho[1];
  }
  const Eigen::MatrixXd info = J.transpose() * w.asDiagonal() * J;
  const Eigen::MatrixXd solved = info.ldlt().solve(J.transpose());  // 5 x N
  return w.cwiseProduct(J.cwiseProduct(solved.transpose()).rowwise().sum());
}

bool MotionFit::Covariance(Eigen::Matrix<double, kMotionDof, kMotionDof>* covariance,
                           Eigen::Matrix<double, 3, 2>* basis) {
  // Ceres' sphere tangent moves t by the angle |delta| / 2 along 0.5 H (H orthonormal, its
  // Jacobian row-major); the basis B is its columns at unit speed.
  Eigen::Matrix<double, 3, 2, Eigen::RowMajor> plus_jacobian;
  ceres::SphereManifold<3>().PlusJacobian(t_.data(), plus_jacobian.data());
  *basis = 2.0 * plus_jacobian;
  ceres::Covariance::Options covariance_options;
  // Seven parameters: the dense SVD is exact and reports rank deficiency instead of failing.
  covariance_options.algorithm_type = ceres::DENSE_SVD;
  covariance_options.num_threads = 1;
  ceres::Covariance covariance_of(covariance_options);
  const double* blocks[] = {q_.coeffs().data(), t_.data()};
  if (!covariance_of.Compute(std::vector<const double*>(blocks, blocks + 2), &problem_)) {
    return false;
  }
  Eigen::Matrix<double, kMotionDof, kMotionDof, Eigen::RowMajor> tangent;
  covariance_of.GetCovarianceMatrixInTangentSpace({blocks[0], blocks[1]}, tangent.data());
  // Ceres' tangents are not at unit speed: the quaternion's delta rotates by 2 |delta|, and the
  // sphere's moves t by |delta| / 2.
  Eigen::Matrix<double, kMotionDof, 1> to_unit_speed;
  to_unit_speed << 2.0, 2.0, 2.0, 0.5, 0.5;
  *covariance = to_unit_speed.asDiagonal() * tangent * to_unit_speed.asDiagonal();
  return true;
}

}  // namespace omnipolar
