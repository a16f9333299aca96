#include "calib/alignment.h"

#include <ceres/ceres.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace omnipolar {
namespace {

constexpr int kRimSamples = 72;

Misplacement FromParams(const double* p) {
  Misplacement m;
  m.offset_mm = Eigen::Vector3d(p[0], p[1], p[2]);
  m.tilt_rad = Eigen::Vector2d(p[3], p[4]);
  return m;
}

// Distances of the modelled rim's pixels from the fitted ellipse.
struct RimCost {
  const Camera& nominal;
  Eigen::Vector2d center;
  Eigen::Matrix2d S;
  double sigma;
  bool operator()(const double* p, double* residuals) const {
    const RowMatrixX2d rim = MisplacedCamera(nominal, FromParams(p)).RimPixels(kRimSamples);
    for (int k = 0; k < kRimSamples; ++k) {
      if (!rim.row(k).allFinite()) return false;
      double t;
      residuals[k] = EllipseDistance(center, S, rim.row(k).transpose(), &t) / sigma;
    }
    return true;
  }
};

struct FeatureCost {
  const Camera& nominal;
  Eigen::Vector3d direction;
  Eigen::Vector2d pixel;
  double sigma;
  bool operator()(const double* p, double* residuals) const {
    Eigen::Vector2d u;
    if (!MisplacedCamera(nominal, FromParams(p)).ProjectDirection(direction, &u)) return false;
    residuals[0] = (u.x() - pixel.x()) / sigma;
    residuals[1] = (u.y() - pixel.y()) / sigma;
    return true;
  }
};

}  // namespace

AlignmentResult Align(const Camera& nominal, const AlignmentObservations& obs,
                      const Misplacement& start) {
  MisplacedCamera check(nominal, start);  // throws for an unsupported camera
  (void)check;
  if (obs.feature_pixels.rows() != obs.feature_directions.rows()) {
    throw std::invalid_argument("Align: feature_pixels and feature_directions differ in rows");
  }
  if (!obs.rim && obs.feature_pixels.rows() < 3) {
    throw std::invalid_argument("Align: needs the rim or at least 3 features");
  }
  if (!(obs.rim_sigma_px > 0.0) || !(obs.feature_sigma_px > 0.0)) {
    throw std::invalid_argument("Align: sigmas must be > 0");
  }
  double p[5] = {start.offset_mm.x(), start.offset_mm.y(), start.offset_mm.z(), start.tilt_rad.x(),
                 start.tilt_rad.y()};
  ceres::Problem problem;
  if (obs.rim) {
    const Eigen::Matrix2d R = Eigen::Rotation2Dd(obs.rim->angle_rad).toRotationMatrix();
    const Eigen::Matrix2d S =
        R * Eigen::Vector2d(obs.rim->semi_major, obs.rim->semi_minor).asDiagonal() * R.transpose();
    problem.AddResidualBlock(
        new ceres::NumericDiffCostFunction<RimCost, ceres::CENTRAL, kRimSamples, 5>(
            new RimCost{nominal, obs.rim->center, S, obs.rim_sigma_px}),
        nullptr, p);
  }
  for (Eigen::Index i = 0; i < obs.feature_pixels.rows(); ++i) {
    problem.AddResidualBlock(
        new ceres::NumericDiffCostFunction<FeatureCost, ceres::CENTRAL, 2, 5>(
            new FeatureCost{nominal, obs.feature_directions.row(i).transpose().normalized(),
                            obs.feature_pixels.row(i).transpose(), obs.feature_sigma_px}),
        new ceres::HuberLoss(3.0), p);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  AlignmentResult result;
  result.misplacement = FromParams(p);
  result.usable = summary.IsSolutionUsable();
  result.message = summary.BriefReport();
  // Covariance from J^T J of the whitened residuals; a singular direction gets infinity.
  ceres::Problem::EvaluateOptions eval;
  ceres::CRSMatrix jac;
  std::vector<double> residuals;
  problem.Evaluate(eval, nullptr, &residuals, nullptr, &jac);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(jac.num_rows, 5);
  for (int r = 0; r < jac.num_rows; ++r) {
    for (int k = jac.rows[r]; k < jac.rows[r + 1]; ++k) J(r, jac.cols[k]) = jac.values[k];
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> eig(J.transpose() * J);
  const double top = eig.eigenvalues().maxCoeff();
  Eigen::Matrix<double, 5, 1> inv;
  for (int i = 0; i < 5; ++i) {
    const double ev = eig.eigenvalues()(i);
    inv(i) = ev > 1e-12 * top ? 1.0 / ev : std::numeric_limits<double>::infinity();
  }
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) {
      double s = 0.0;
      for (int i = 0; i < 5; ++i) {
        const double w = eig.eigenvectors()(r, i) * eig.eigenvectors()(c, i);
        if (w != 0.0) s += w * inv(i);
      }
      result.covariance(r, c) = s;
    }
  }
  const int rim_rows = obs.rim ? kRimSamples : 0;
  double rim_ss = 0.0, feature_ss = 0.0;
  for (int i = 0; i < rim_rows; ++i) rim_ss += residuals[i] * residuals[i];
  for (size_t i = rim_rows; i < residuals.size(); ++i) feature_ss += residuals[i] * residuals[i];
  if (rim_rows) result.rim_rms_px = obs.rim_sigma_px * std::sqrt(rim_ss / rim_rows);
  const size_t nf = residuals.size() - rim_rows;
  if (nf) result.feature_rms_px = obs.feature_sigma_px * std::sqrt(feature_ss / nf);
  return result;
}

std::vector<std::string> AlignmentAdvice(const AlignmentResult& result, double tolerance_mm,
                                         double tolerance_deg) {
  std::vector<std::string> advice;
  char line[200];
  const Eigen::Vector3d& o = result.misplacement.offset_mm;
  const auto sigma = [&](int k) { return std::sqrt(result.covariance(k, k)); };
  // A correction within 2 sigma of zero is not advised: the rim alone, say, leaves sideways
  // offset against tilt open, and a number from that direction would send the assembler off.
  const auto undetermined = [&](int k, double value, double scale, const char* what,
                                const char* unit) {
    if (std::abs(value) >= 2.0 * sigma(k) * scale) return false;
    std::snprintf(line, sizeof line,
                  "%s not determined (%.2f +- %.2f %s): add pattern features to the view", what,
                  value, sigma(k) * scale, unit);
    advice.emplace_back(line);
    return true;
  };
  // The camera sits at F' + o; undo it by moving it by -o.
  if (std::abs(o.z()) >= tolerance_mm && !undetermined(2, o.z(), 1.0, "axial offset", "mm")) {
    std::snprintf(line, sizeof line, "move the camera %.2f mm %s the mirror", std::abs(o.z()),
                  o.z() < 0 ? "towards" : "away from");
    advice.emplace_back(line);
  }
  const char* axes[2] = {"x", "y"};
  const char* offsets[2] = {"offset along x", "offset along y"};
  const char* tilts[2] = {"tilt about x", "tilt about y"};
  for (int i = 0; i < 2; ++i) {
    if (std::abs(o(i)) >= tolerance_mm && !undetermined(i, o(i), 1.0, offsets[i], "mm")) {
      std::snprintf(line, sizeof line, "move the camera %.2f mm along %s%s", std::abs(o(i)),
                    o(i) < 0 ? "+" : "-", axes[i]);
      advice.emplace_back(line);
    }
  }
  for (int i = 0; i < 2; ++i) {
    const double deg = result.misplacement.tilt_rad(i) * 180.0 / M_PI;
    if (std::abs(deg) >= tolerance_deg &&
        !undetermined(3 + i, deg, 180.0 / M_PI, tilts[i], "deg")) {
      std::snprintf(line, sizeof line, "tilt the camera %.2f deg about %s", -deg, axes[i]);
      advice.emplace_back(line);
    }
  }
  if (advice.empty()) advice.emplace_back("aligned within tolerance");
  return advice;
}

}  // namespace omnipolar
