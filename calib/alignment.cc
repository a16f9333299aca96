#include "calib/alignment.h"

#include <ceres/ceres.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace omnipolar {
namespace {

constexpr int kRimSamples = 72;         // the ellipse form: model rim points compared
constexpr int kRimCurveSamples = 720;   // the edge-point form: the model rim as a polyline
constexpr int kDiscCurveSamples = 360;  // ... and the disc's (sagitta < 0.01 px for both)
constexpr double kHuberSigmas = 3.0;    // feature and target residuals beyond 3 sigma
constexpr double kMinCameraRadiusMm = 1.0;
// Forward differences: every model evaluation is a set of Newton solves, and the Jacobian's
// accuracy (~1e-8 relative) is far beyond what the steps and the covariance need.
constexpr ceres::NumericDiffMethodType kDiff = ceres::FORWARD;

Misplacement FromParams(const double* p) {
  Misplacement m;
  m.offset_mm = Eigen::Vector3d(p[0], p[1], p[2]);
  m.tilt_rad = Eigen::Vector2d(p[3], p[4]);
  return m;
}

// Signed distance (positive away from the centroid) of p from the closed polyline `curve`:
// the nearest vertex on a coarse pass, then the two segments beside the nearest fine vertex.
double CurveDistance(const RowMatrixX2d& curve, const Eigen::Vector2d& centroid,
                     const Eigen::Vector2d& p) {
  const int n = static_cast<int>(curve.rows());
  constexpr int kCoarseStep = 8;
  int best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; i += kCoarseStep) {
    const double d2 = (curve.row(i).transpose() - p).squaredNorm();
    if (d2 < best_d2) best_d2 = d2, best = i;
  }
  const int centre = best;
  for (int k = -kCoarseStep; k <= kCoarseStep; ++k) {
    const int i = ((centre + k) % n + n) % n;
    const double d2 = (curve.row(i).transpose() - p).squaredNorm();
    if (d2 < best_d2) best_d2 = d2, best = i;
  }
  double nearest = std::sqrt(best_d2);
  Eigen::Vector2d foot = curve.row(best).transpose();
  for (int side : {-1, 1}) {
    const Eigen::Vector2d a = curve.row(best).transpose();
    const Eigen::Vector2d b = curve.row(((best + side) % n + n) % n).transpose();
    const Eigen::Vector2d ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const Eigen::Vector2d q = a + t * ab;
    const double d = (p - q).norm();
    if (d < nearest) nearest = d, foot = q;
  }
  return (p - foot).dot(foot - centroid) >= 0.0 ? nearest : -nearest;
}

// The lens of one evaluation: the estimated block when the distortion is fitted, else fixed.
RadTan LensOf(const RadTan& fixed, const double* lens) {
  return lens == nullptr ? fixed : RadTan{lens[0], lens[1], lens[2], lens[3]};
}

bool CurveOk(const RowMatrixX2d& curve, Eigen::Vector2d* centroid) {
  if (!curve.allFinite()) return false;
  *centroid = curve.colwise().mean().transpose();
  return true;
}

// Distances of the modelled rim's pixels from the fitted ellipse (the ellipse form).
struct RimEllipseCost {
  const Camera& nominal;
  RadTan distortion;
  Eigen::Vector2d center;
  Eigen::Matrix2d S;
  double sigma;
  bool operator()(const double* p, double* residuals) const {
    return (*this)(p, nullptr, residuals);
  }
  bool operator()(const double* p, const double* lens, double* residuals) const {
    const RowMatrixX2d rim =
        MisplacedCamera(nominal, FromParams(p), LensOf(distortion, lens)).RimPixels(kRimSamples);
    for (int k = 0; k < kRimSamples; ++k) {
      if (!rim.row(k).allFinite()) return false;
      double t;
      residuals[k] = EllipseDistance(center, S, rim.row(k).transpose(), &t) / sigma;
    }
    return true;
  }
};

// Distances of detected rim edge points from the modelled rim.
struct RimPointsCost {
  const Camera& nominal;
  RadTan distortion;
  const RowMatrixX2d& points;
  double sigma;
  bool fit_lens;  // params[1] is the lens
  bool operator()(double const* const* params, double* residuals) const {
    const RadTan lens = LensOf(distortion, fit_lens ? params[1] : nullptr);
    const RowMatrixX2d curve =
        MisplacedCamera(nominal, FromParams(params[0]), lens).RimPixels(kRimCurveSamples);
    Eigen::Vector2d centroid;
    if (!CurveOk(curve, &centroid)) return false;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      residuals[i] = CurveDistance(curve, centroid, points.row(i).transpose()) / sigma;
    }
    return true;
  }
};

// Distances of detected disc edge points from the modelled edge of the camera's reflection.
// The mirror solutions of the last evaluation start the next (Ceres evaluates one block at a
// time on this single-threaded solve).
struct DiscPointsCost {
  const Camera& nominal;
  RadTan distortion;
  const RowMatrixX2d& points;
  double sigma;
  bool fit_lens;  // params[2] is the lens
  mutable RowMatrixX2d mirror_xy;
  bool operator()(double const* const* params, double* residuals) const {
    if (!(params[1][0] > kMinCameraRadiusMm)) return false;
    const RadTan lens = LensOf(distortion, fit_lens ? params[2] : nullptr);
    const RowMatrixX2d curve = MisplacedCamera(nominal, FromParams(params[0]), lens, params[1][0])
                                   .DiscPixels(kDiscCurveSamples, &mirror_xy);
    Eigen::Vector2d centroid;
    if (!CurveOk(curve, &centroid)) return false;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      residuals[i] = CurveDistance(curve, centroid, points.row(i).transpose()) / sigma;
    }
    return true;
  }
};

// A feature at a known direction (a point at infinity) or a target point at a known position.
struct PointCost {
  const Camera& nominal;
  RadTan distortion;
  Eigen::Vector3d point;
  bool finite;
  Eigen::Vector2d pixel;
  double sigma;
  mutable Eigen::Vector2d mirror_xy = Eigen::Vector2d::Constant(std::nan(""));
  bool operator()(const double* p, double* residuals) const {
    return (*this)(p, nullptr, residuals);
  }
  bool operator()(const double* p, const double* lens, double* residuals) const {
    const MisplacedCamera camera(nominal, FromParams(p), LensOf(distortion, lens));
    Eigen::Vector2d u;
    if (!(finite ? camera.ProjectPoint(point, &u, &mirror_xy)
                 : camera.ProjectDirection(point, &u))) {
      return false;
    }
    residuals[0] = (u.x() - pixel.x()) / sigma;
    residuals[1] = (u.y() - pixel.y()) / sigma;
    return true;
  }
};

Eigen::Matrix<double, 5, 1> FromParamsVector(const double* p) {
  return Eigen::Matrix<double, 5, 1>(p[0], p[1], p[2], p[3], p[4]);
}

// (p - mean) / sigma where sigma > 0, 0 elsewhere.
struct PriorCost {
  Eigen::Matrix<double, 5, 1> mean;
  Eigen::Matrix<double, 5, 1> sigma;
  bool operator()(double const* const* params, double* residuals) const {
    for (int i = 0; i < 5; ++i) {
      residuals[i] = sigma(i) > 0.0 ? (params[0][i] - mean(i)) / sigma(i) : 0.0;
    }
    return true;
  }
};

void CheckRows(const char* a, Eigen::Index na, const char* b, Eigen::Index nb) {
  if (na != nb) {
    throw std::invalid_argument(std::string("Align: ") + a + " has " + std::to_string(na) +
                                " rows but " + b + " " + std::to_string(nb));
  }
}

}  // namespace

AlignmentResult Align(const Camera& nominal, const AlignmentObservations& obs,
                      const Misplacement& start) {
  MisplacedCamera check(nominal, start, obs.distortion);  // throws for an unsupported camera
  (void)check;
  CheckRows("feature_pixels", obs.feature_pixels.rows(), "feature_directions",
            obs.feature_directions.rows());
  CheckRows("target_pixels", obs.target_pixels.rows(), "target_points", obs.target_points.rows());
  const bool rim_points = obs.rim_points.rows() > 0;
  const bool has_rim = rim_points || obs.rim.has_value();
  const Eigen::Index points = obs.feature_pixels.rows() + obs.target_pixels.rows();
  if (!has_rim && points < 3) {
    throw std::invalid_argument("Align: needs the rim or at least 3 features or target points");
  }
  if (rim_points && obs.rim_points.rows() < 6) {
    throw std::invalid_argument("Align: rim_points needs at least 6 points, got " +
                                std::to_string(obs.rim_points.rows()));
  }
  if (!(obs.rim_sigma_px > 0.0) || !(obs.feature_sigma_px > 0.0) || !(obs.disc_sigma_px > 0.0) ||
      !(obs.target_sigma_px > 0.0)) {
    throw std::invalid_argument("Align: sigmas must be > 0");
  }
  if (obs.fit_distortion && obs.target_pixels.rows() < 3) {
    throw std::invalid_argument("Align: fit_distortion needs at least 3 target points");
  }
  double p[5] = {start.offset_mm.x(), start.offset_mm.y(), start.offset_mm.z(), start.tilt_rad.x(),
                 start.tilt_rad.y()};
  const RadTan lens0 = IsZero(obs.distortion) ? nominal.distortion() : obs.distortion;
  double lens[4] = {lens0[0], lens0[1], lens0[2], lens0[3]};
  const bool fit = obs.fit_distortion;
  const double default_radius = MisplacedCamera(nominal, start).camera_radius_mm();
  double radius[1] = {obs.camera_radius_mm > 0.0 ? obs.camera_radius_mm : default_radius};
  const bool has_disc = obs.disc_points.rows() >= 6;

  ceres::Problem problem;
  // The blocks in a fixed order (the Jacobian's columns below): p, then the lens, then the
  // camera radius.
  problem.AddParameterBlock(p, 5);
  if (fit) problem.AddParameterBlock(lens, 4);
  if (has_disc) problem.AddParameterBlock(radius, 1);
  // Residual rows per kind of observation, in the order the blocks are added.
  struct Group {
    int rows;
    double sigma;
  };
  std::vector<Group> groups;  // rim, disc, features, targets
  if (rim_points) {
    auto* cost = new ceres::DynamicNumericDiffCostFunction<RimPointsCost, kDiff>(
        new RimPointsCost{nominal, obs.distortion, obs.rim_points, obs.rim_sigma_px, fit});
    cost->AddParameterBlock(5);
    if (fit) cost->AddParameterBlock(4);
    cost->SetNumResiduals(static_cast<int>(obs.rim_points.rows()));
    std::vector<double*> blocks = {p};
    if (fit) blocks.push_back(lens);
    problem.AddResidualBlock(cost, nullptr, blocks);
    groups.push_back({static_cast<int>(obs.rim_points.rows()), obs.rim_sigma_px});
  } else if (obs.rim) {
    const Eigen::Matrix2d R = Eigen::Rotation2Dd(obs.rim->angle_rad).toRotationMatrix();
    const Eigen::Matrix2d S =
        R * Eigen::Vector2d(obs.rim->semi_major, obs.rim->semi_minor).asDiagonal() * R.transpose();
    auto* functor =
        new RimEllipseCost{nominal, obs.distortion, obs.rim->center, S, obs.rim_sigma_px};
    if (fit) {
      problem.AddResidualBlock(
          new ceres::NumericDiffCostFunction<RimEllipseCost, ceres::CENTRAL, kRimSamples, 5, 4>(
              functor),
          nullptr, p, lens);
    } else {
      problem.AddResidualBlock(
          new ceres::NumericDiffCostFunction<RimEllipseCost, ceres::CENTRAL, kRimSamples, 5>(
              functor),
          nullptr, p);
    }
    groups.push_back({kRimSamples, obs.rim_sigma_px});
  } else {
    groups.push_back({0, obs.rim_sigma_px});
  }
  if (has_disc) {
    auto* cost = new ceres::DynamicNumericDiffCostFunction<DiscPointsCost, kDiff>(
        new DiscPointsCost{nominal, obs.distortion, obs.disc_points, obs.disc_sigma_px, fit, {}});
    cost->AddParameterBlock(5);
    cost->AddParameterBlock(1);
    if (fit) cost->AddParameterBlock(4);
    cost->SetNumResiduals(static_cast<int>(obs.disc_points.rows()));
    std::vector<double*> blocks = {p, radius};
    if (fit) blocks.push_back(lens);
    problem.AddResidualBlock(cost, nullptr, blocks);
    problem.SetParameterLowerBound(radius, 0, kMinCameraRadiusMm);
    groups.push_back({static_cast<int>(obs.disc_points.rows()), obs.disc_sigma_px});
  } else {
    groups.push_back({0, obs.disc_sigma_px});
  }
  auto add_points = [&](const RowMatrixX2d& pixels, const RowMatrixX3d& where, bool finite,
                        double sigma) {
    for (Eigen::Index i = 0; i < pixels.rows(); ++i) {
      const Eigen::Vector3d point = finite ? Eigen::Vector3d(where.row(i).transpose())
                                           : Eigen::Vector3d(where.row(i).transpose().normalized());
      auto* functor =
          new PointCost{nominal, obs.distortion, point, finite, pixels.row(i).transpose(), sigma};
      if (fit) {
        problem.AddResidualBlock(
            new ceres::NumericDiffCostFunction<PointCost, kDiff, 2, 5, 4>(functor),
            new ceres::HuberLoss(kHuberSigmas), p, lens);
      } else {
        problem.AddResidualBlock(
            new ceres::NumericDiffCostFunction<PointCost, kDiff, 2, 5>(functor),
            new ceres::HuberLoss(kHuberSigmas), p);
      }
    }
    groups.push_back({static_cast<int>(2 * pixels.rows()), sigma});
  };
  add_points(obs.feature_pixels, obs.feature_directions, false, obs.feature_sigma_px);
  add_points(obs.target_pixels, obs.target_points, true, obs.target_sigma_px);

  if ((obs.prior_sigma.array() > 0.0).any()) {
    auto* prior = new ceres::DynamicNumericDiffCostFunction<PriorCost, kDiff>(
        new PriorCost{FromParamsVector(p), obs.prior_sigma});
    prior->AddParameterBlock(5);
    prior->SetNumResiduals(5);
    problem.AddResidualBlock(prior, nullptr, p);
    groups.push_back({5, 1.0});
  }

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = obs.max_iterations;
  options.function_tolerance = 1e-10;
  options.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  AlignmentResult result;
  result.misplacement = FromParams(p);
  result.camera_radius_mm = radius[0];
  result.distortion = fit ? RadTan{lens[0], lens[1], lens[2], lens[3]} : obs.distortion;
  result.usable = summary.IsSolutionUsable();
  result.message = summary.BriefReport();

  // Covariance from J^T J of the whitened residuals, each kind's rows scaled down by its
  // residuals' excess over its sigma; a singular direction gets infinity.
  ceres::Problem::EvaluateOptions eval;
  eval.apply_loss_function = false;
  ceres::CRSMatrix jac;
  std::vector<double> residuals;
  eval.parameter_blocks = {p};
  if (fit) eval.parameter_blocks.push_back(lens);
  if (has_disc) eval.parameter_blocks.push_back(radius);
  problem.Evaluate(eval, nullptr, &residuals, nullptr, &jac);
  const int cols = jac.num_cols;  // 5, + 4 with the lens, + 1 with the camera radius
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(jac.num_rows, cols);
  for (int r = 0; r < jac.num_rows; ++r) {
    for (int k = jac.rows[r]; k < jac.rows[r + 1]; ++k) J(r, jac.cols[k]) = jac.values[k];
  }
  double prior_rms = 0.0;
  double* rms[5] = {&result.rim_rms_px, &result.disc_rms_px, &result.feature_rms_px,
                    &result.target_rms_px, &prior_rms};
  int row = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    const int n = groups[g].rows;
    if (n == 0) continue;
    double ss = 0.0;
    for (int i = row; i < row + n; ++i) ss += residuals[i] * residuals[i];
    const double whitened_rms = std::sqrt(ss / n);
    *rms[g] = groups[g].sigma * whitened_rms;
    if (g < 4) J.middleRows(row, n) /= std::max(1.0, whitened_rms);  // the prior is as given
    row += n;
  }
  const Eigen::MatrixXd JtJ = J.transpose() * J;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(JtJ);
  const double top = eig.eigenvalues().maxCoeff();
  Eigen::VectorXd inv(cols);
  for (int i = 0; i < cols; ++i) {
    const double ev = eig.eigenvalues()(i);
    inv(i) = ev > 1e-12 * top ? 1.0 / ev : std::numeric_limits<double>::infinity();
  }
  // The Jacobian's columns: p (0-4), the lens (5-8) when fitted, the camera radius last.
  const auto marginal = [&](int r, int c) {
    double s = 0.0;
    for (int i = 0; i < cols; ++i) {
      const double w = eig.eigenvectors()(r, i) * eig.eigenvectors()(c, i);
      if (w != 0.0) s += w * inv(i);
    }
    return s;
  };
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) result.covariance(r, c) = marginal(r, c);
  }
  if (fit) {
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) result.distortion_covariance(r, c) = marginal(5 + r, 5 + c);
    }
  }
  return result;
}

std::vector<std::string> AlignmentAdvice(const AlignmentResult& result, double tolerance_mm,
                                         double tolerance_deg) {
  std::vector<std::string> advice;
  char line[200];
  const Eigen::Vector3d& o = result.misplacement.offset_mm;
  const auto sigma = [&](int k) { return std::sqrt(result.covariance(k, k)); };
  // A component is advised only when it is determined: its 2 sigma within its tolerance. The
  // rim alone, say, leaves sideways offset against tilt open, and a number from that valley
  // (however far from zero it lands) would send the assembler off.
  const auto undetermined = [&](int k, double value, double scale, double tolerance,
                                const char* what, const char* unit) {
    if (2.0 * sigma(k) * scale <= tolerance) return false;
    std::snprintf(line, sizeof line,
                  "%s not determined (%.2f +- %.2f %s): add target features to the view", what,
                  value, sigma(k) * scale, unit);
    advice.emplace_back(line);
    return true;
  };
  // The camera sits at F' + o; undo it by moving it by -o.
  if (!undetermined(2, o.z(), 1.0, tolerance_mm, "axial offset", "mm") &&
      std::abs(o.z()) >= tolerance_mm) {
    std::snprintf(line, sizeof line, "move the camera %.2f mm %s the mirror", std::abs(o.z()),
                  o.z() < 0 ? "towards" : "away from");
    advice.emplace_back(line);
  }
  const char* axes[2] = {"x", "y"};
  const char* offsets[2] = {"offset along x", "offset along y"};
  const char* tilts[2] = {"tilt about x", "tilt about y"};
  for (int i = 0; i < 2; ++i) {
    if (!undetermined(i, o(i), 1.0, tolerance_mm, offsets[i], "mm") &&
        std::abs(o(i)) >= tolerance_mm) {
      std::snprintf(line, sizeof line, "move the camera %.2f mm along %s%s", std::abs(o(i)),
                    o(i) < 0 ? "+" : "-", axes[i]);
      advice.emplace_back(line);
    }
  }
  for (int i = 0; i < 2; ++i) {
    const double deg = result.misplacement.tilt_rad(i) * 180.0 / M_PI;
    if (!undetermined(3 + i, deg, 180.0 / M_PI, tolerance_deg, tilts[i], "deg") &&
        std::abs(deg) >= tolerance_deg) {
      std::snprintf(line, sizeof line, "tilt the camera %.2f deg about %s", -deg, axes[i]);
      advice.emplace_back(line);
    }
  }
  if (advice.empty()) advice.emplace_back("aligned within tolerance");
  return advice;
}

}  // namespace omnipolar
