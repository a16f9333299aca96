#include "pipeline/refine_fit.h"

#include <ceres/covariance.h>
#include <ceres/crs_matrix.h>
#include <ceres/jet.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/sized_cost_function.h>
#include <ceres/sphere_manifold.h>

#include <algorithm>
#include <memory>

namespace omnipolar {
namespace {

// E = R(q) [t]x and its derivatives with respect to (q, t) (9 x 7, E row-major), computed once
// per parameter value and shared by every pair's cost: the pairs then cost a few dot products
// each instead of a Jet evaluation of R (which was ~80 % of the refinement's time).
class EssentialCache {
 public:
  using Jet = ceres::Jet<double, 7>;

  void Update(const double* q, const double* t) {
    if (valid_ && std::equal(q, q + 4, q_) && std::equal(t, t + 3, t_)) return;
    std::copy(q, q + 4, q_), std::copy(t, t + 3, t_);
    Eigen::Quaternion<Jet> rotation;
    for (int k = 0; k < 4; ++k) rotation.coeffs()(k) = Jet(q[k], k);
    Eigen::Matrix<Jet, 3, 1> direction;
    for (int k = 0; k < 3; ++k) direction(k) = Jet(t[k], 4 + k);
    Eigen::Matrix<Jet, 3, 3> skew;
    skew << Jet(0.0), -direction(2), direction(1), direction(2), Jet(0.0), -direction(0),
        -direction(1), direction(0), Jet(0.0);
    const Eigen::Matrix<Jet, 3, 3> E = rotation.toRotationMatrix() * skew;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        E_(i, j) = E(i, j).a;
        dE_.row(3 * i + j) = E(i, j).v.transpose();
      }
    }
    valid_ = true;
  }
  const Eigen::Matrix3d& E() const { return E_; }
  const Eigen::Matrix<double, 9, 7>& dE() const { return dE_; }

 private:
  bool valid_ = false;
  double q_[4] = {}, t_[3] = {};
  Eigen::Matrix3d E_;
  Eigen::Matrix<double, 9, 7> dE_;
};

// One pair's Sampson error (refine_sampson.h) with its analytic derivative through E: with
// c = E b1, a = E^T b2, f = b2.c, p = J1^T a, q = J2^T c and g = |p|^2 + |q|^2,
// dr/dE = b2 b1^T / sqrt(g) - f / g^(3/2) (b2 (J1 p)^T + (J2 q) b1^T).
class SampsonCost final : public ceres::SizedCostFunction<1, 4, 3> {
 public:
  SampsonCost(BearingObservation o1, BearingObservation o2, std::shared_ptr<EssentialCache> cache)
      : o1_(std::move(o1)), o2_(std::move(o2)), cache_(std::move(cache)) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    cache_->Update(parameters[0], parameters[1]);
    const Eigen::Matrix3d& E = cache_->E();
    const Eigen::Vector3d& b1 = o1_.bearing;
    const Eigen::Vector3d& b2 = o2_.bearing;
    const Eigen::Vector3d c = E * b1, a = E.transpose() * b2;
    const double f = b2.dot(c);
    const Eigen::Vector2d p = o1_.jacobian.transpose() * a, q = o2_.jacobian.transpose() * c;
    const double g = p.squaredNorm() + q.squaredNorm() + 1e-30;  // floor: see SampsonErrorPx
    const double inv_root = 1.0 / std::sqrt(g);
    residuals[0] = f * inv_root;
    if (jacobians == nullptr) return true;
    const double k = f * inv_root / g;
    const Eigen::Matrix3d dr_dE =
        (b2 * b1.transpose()) * inv_root -
        k * (b2 * (o1_.jacobian * p).transpose() + (o2_.jacobian * q) * b1.transpose());
    const Eigen::Matrix<double, 1, 9> flat =
        Eigen::Map<const Eigen::Matrix<double, 1, 9, Eigen::RowMajor>>(
            Eigen::Matrix<double, 3, 3, Eigen::RowMajor>(dr_dE).data());
    const Eigen::Matrix<double, 1, 7> row = flat * cache_->dE();
    if (jacobians[0]) std::copy(row.data(), row.data() + 4, jacobians[0]);
    if (jacobians[1]) std::copy(row.data() + 4, row.data() + 7, jacobians[1]);
    return true;
  }

 private:
  BearingObservation o1_, o2_;
  std::shared_ptr<EssentialCache> cache_;
};

// A new loss (owned by the caller, or by the problem it is given to); null for least squares.
ceres::LossFunction* MakeLoss(const RefineOptions& options) {
  switch (options.loss) {
    case RefineLoss::kHuber:
      return new ceres::HuberLoss(options.loss_scale_px);
    case RefineLoss::kCauchy:
      return new ceres::CauchyLoss(options.loss_scale_px);
    case RefineLoss::kNone:
      break;
  }
  return nullptr;
}

}  // namespace

MotionFit::MotionFit(const Motion& start, const BearingPairs& pairs, std::vector<int> used,
                     const RefineOptions& options)
    : q_(start.R), t_(start.t.normalized()), used_(std::move(used)), options_(options) {
  const auto cache = std::make_shared<EssentialCache>();  // num_threads = 1: one evaluator
  for (const int i : used_) {
    problem_.AddResidualBlock(new SampsonCost(pairs[i].first, pairs[i].second, cache),
                              MakeLoss(options), q_.coeffs().data(), t_.data());
  }
  problem_.SetManifold(q_.coeffs().data(), new ceres::EigenQuaternionManifold);
  problem_.SetManifold(t_.data(), new ceres::SphereManifold<3>);
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // 5 unknowns, N rows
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
