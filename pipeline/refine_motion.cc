#include "pipeline/refine_motion.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>
#include <vector>

#include "geometry/check.h"
#include "pipeline/refine_fit.h"
#include "pipeline/refine_sampson.h"

namespace omnipolar {
namespace {

constexpr double kUnitTolerance = 1e-6;  // |t| = 1 within this
constexpr double kMadToSigma = 1.4826;   // sigma = 1.4826 median |r| for a Gaussian r

BearingPairs Observe(const Eigen::Ref<const RowMatrixX2d>& u1,
                     const Eigen::Ref<const RowMatrixX2d>& u2, const Camera& cam1,
                     const Camera& cam2) {
  BearingPairs pairs;
  pairs.reserve(u1.rows());
  for (Eigen::Index i = 0; i < u1.rows(); ++i) {
    const auto o1 = ObserveBearing(cam1, u1.row(i).transpose());
    const auto o2 = ObserveBearing(cam2, u2.row(i).transpose());
    if (!o1 || !o2) {
      std::ostringstream out;
      out << "pixel " << (o1 ? "u2" : "u1") << "[" << i
          << "] = " << FormatMatrix((o1 ? u2 : u1).row(i)) << " is not on the mirror of camera "
          << (o1 ? 2 : 1);
      ThrowInvalid(out.str());
    }
    pairs.emplace_back(*o1, *o2);
  }
  return pairs;
}

void CheckInput(const Motion& initial, const Eigen::Ref<const RowMatrixX2d>& u1,
                const Eigen::Ref<const RowMatrixX2d>& u2) {
  if (u1.rows() != u2.rows()) {
    ThrowInvalid("u1 and u2 must have the same number of rows, got " + std::to_string(u1.rows()) +
                 " and " + std::to_string(u2.rows()));
  }
  if (u1.rows() < kMotionDof) {
    ThrowInvalid("motion refinement needs >= 5 pairs (5 degrees of freedom), got " +
                 std::to_string(u1.rows()));
  }
  CheckFinite(u1, "u1");
  CheckFinite(u2, "u2");
  CheckFinite(initial.R, "R");
  CheckRotation(initial.R, "R");
  CheckFinite(initial.t, "t");
  if (std::abs(initial.t.norm() - 1.0) > kUnitTolerance) {
    std::ostringstream out;
    out.precision(12);
    out << "t must be a unit vector (|t| = 1 within " << kUnitTolerance
        << "), got |t| = " << initial.t.norm();
    ThrowInvalid(out.str());
  }
}

double RobustSigmaPx(const std::vector<double>& r) {
  std::vector<double> abs_r(r.size());
  for (size_t i = 0; i < r.size(); ++i) abs_r[i] = std::abs(r[i]);
  const auto mid = abs_r.begin() + abs_r.size() / 2;
  std::nth_element(abs_r.begin(), mid, abs_r.end());
  return kMadToSigma * *mid;
}

// sqrt(sum r^2 / (N - 5)) without a loss, the robust estimate with one.
double EstimateSigmaPx(const std::vector<double>& r, RefineLoss loss) {
  if (loss != RefineLoss::kNone) return RobustSigmaPx(r);
  if (r.size() <= kMotionDof) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0.0;
  for (const double x : r) sum += x * x;
  return std::sqrt(sum / static_cast<double>(r.size() - kMotionDof));
}

Eigen::VectorXd AllResiduals(const Motion& m, const BearingPairs& pairs) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(pairs.size()));
  for (size_t i = 0; i < pairs.size(); ++i) {
    r(static_cast<Eigen::Index>(i)) =
        SampsonErrorPx<double>(m.R, m.t, pairs[i].first, pairs[i].second);
  }
  return r;
}

// Whether the rays of a pair meet in front of both cameras under the motion, or are parallel
// within noise_px (k sigma) of angular noise (a point at infinity, whose depth has no sign).
// Depths from the midpoint triangulation lambda1 b1 - lambda2 R^T b2 = t, in F1.
bool InFront(const std::pair<BearingObservation, BearingObservation>& pair, const Motion& m,
             double noise_px) {
  const Eigen::Vector3d& b1 = pair.first.bearing;
  const Eigen::Vector3d b2_in_1 = m.R.transpose() * pair.second.bearing;
  Eigen::Matrix<double, 3, 2> A;
  A << b1, -b2_in_1;
  const Eigen::Vector2d depth = A.colPivHouseholderQr().solve(m.t);
  if (depth.minCoeff() > 0.0) return true;
  const double parallax_rad = std::atan2(b1.cross(b2_in_1).norm(), b1.dot(b2_in_1));
  const double noise_rad =
      noise_px * std::sqrt(pair.first.jacobian.squaredNorm() + pair.second.jacobian.squaredNorm());
  return parallax_rad < noise_rad;
}

}  // namespace

void RefineOptions::Check() const {
  CheckPositive(loss_scale_px, "loss_scale_px");
  if (sigma_px) CheckPositive(*sigma_px, "sigma_px");
  if (inlier_threshold_sigma) CheckPositive(*inlier_threshold_sigma, "inlier_threshold_sigma");
  if (max_iterations < 1) {
    ThrowInvalid("max_iterations must be >= 1, got " + std::to_string(max_iterations));
  }
  if (max_selection_rounds < 1) {
    ThrowInvalid("max_selection_rounds must be >= 1, got " + std::to_string(max_selection_rounds));
  }
}

RefinedMotion RefineMotion(const Motion& initial, const Eigen::Ref<const RowMatrixX2d>& u1,
                           const Eigen::Ref<const RowMatrixX2d>& u2, const Camera& cam1,
                           const Camera& cam2, const RefineOptions& options,
                           const std::vector<bool>* initial_inliers) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  CheckInput(initial, u1, u2);
  const BearingPairs pairs = Observe(u1, u2, cam1, cam2);
  const int n = static_cast<int>(pairs.size());

  std::vector<int> used;
  if (initial_inliers && static_cast<int>(initial_inliers->size()) != n) {
    ThrowInvalid("inliers must have one flag per pair (" + std::to_string(n) + "), got " +
                 std::to_string(initial_inliers->size()));
  }
  for (int i = 0; i < n; ++i) {
    if (!initial_inliers || (*initial_inliers)[i]) used.push_back(i);
  }
  if (used.size() < kMotionDof) {
    ThrowInvalid("motion refinement needs >= 5 pairs (5 degrees of freedom), got " +
                 std::to_string(used.size()) + " inliers");
  }
  auto fit = std::make_unique<MotionFit>(initial, pairs, used, options);
  Eigen::VectorXd residuals = AllResiduals(fit->motion(), pairs);
  Eigen::VectorXd leverage = fit->Leverage(residuals);
  int rounds = 1;
  while (options.inlier_threshold_sigma && rounds < options.max_selection_rounds) {
    std::vector<double> fitted;
    for (const int i : fit->used()) fitted.push_back(residuals(i));
    const double sigma = options.sigma_px ? *options.sigma_px : RobustSigmaPx(fitted);
    const double threshold = *options.inlier_threshold_sigma * sigma;
    // Leave-one-out residuals: r / (1 - h) for the fitted pairs (exact for linear least
    // squares), r for the others.
    Eigen::VectorXd loo = residuals;
    for (size_t k = 0; k < fit->used().size(); ++k) {
      loo(fit->used()[k]) /= std::max(1.0 - leverage(static_cast<Eigen::Index>(k)), 1e-12);
    }
    const Motion motion = fit->motion();
    std::vector<int> kept;
    for (int i = 0; i < n; ++i) {
      if (std::abs(loo(i)) < threshold && InFront(pairs[i], motion, threshold)) kept.push_back(i);
    }
    if (kept == fit->used() || kept.size() <= kMotionDof) break;
    fit = std::make_unique<MotionFit>(fit->motion(), pairs, kept, options);
    residuals = AllResiduals(fit->motion(), pairs);
    leverage = fit->Leverage(residuals);
    ++rounds;
  }

  RefinedMotion out;
  out.motion = fit->motion();
  out.E = out.motion.R * Skew(out.motion.t);
  const ceres::Solver::Summary& summary = fit->summary();
  out.cost = summary.final_cost;
  out.iterations = static_cast<int>(summary.num_successful_steps + summary.num_unsuccessful_steps);
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.residuals_px = residuals;
  out.leverage = Eigen::VectorXd::Zero(n);
  out.inliers.assign(n, false);
  std::vector<double> fitted;
  for (size_t k = 0; k < fit->used().size(); ++k) {
    const int i = fit->used()[k];
    out.leverage(i) = leverage(static_cast<Eigen::Index>(k));
    out.inliers[i] = true;
    fitted.push_back(residuals(i));
  }
  out.num_inliers = static_cast<int>(fitted.size());
  out.selection_rounds = options.inlier_threshold_sigma ? rounds : 0;
  out.sigma_px = options.sigma_px ? *options.sigma_px : EstimateSigmaPx(fitted, options.loss);

  out.covariance.setConstant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Matrix<double, kMotionDof, kMotionDof> unscaled;
  if (fit->Covariance(&unscaled, &out.translation_basis)) {
    out.covariance = out.sigma_px * out.sigma_px * unscaled;  // px^-2 -> rad^2
  }
  constexpr double kDegPerRad = 180.0 / M_PI;
  out.sigma_rotation_deg = kDegPerRad * std::sqrt(out.covariance.topLeftCorner<3, 3>().trace());
  out.sigma_translation_deg =
      kDegPerRad * std::sqrt(out.covariance.bottomRightCorner<2, 2>().trace());
  out.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace omnipolar
