#include "calib/rig_model_fit.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <tuple>

namespace omnipolar {
namespace {

constexpr double kUnitTolerance = 1e-6;  // |t| = 1 and R^T R = I, as the pipeline returns them
constexpr double kDegPerRad = 57.295779513082320876798;

template <typename T>
using Matrix3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vector3 = Eigen::Matrix<T, 3, 1>;

template <typename T>
Matrix3<T> RotZ(double angle_rad) {
  const T c = T(std::cos(angle_rad)), s = T(std::sin(angle_rad));
  Matrix3<T> R;
  R << c, -s, T(0), s, c, T(0), T(0), T(0), T(1);
  return R;
}

Eigen::Matrix3d RotAbout(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis).toRotationMatrix();
}

// The fitted rig in the gauge frame (axis = z through the origin, F0 = (r, 0, h)).
struct GaugeRig {
  double offset_mm = 0.0;
  Eigen::Matrix3d camera_rotation = Eigen::Matrix3d::Identity();  // camera -> gauge
  Eigen::Vector3d rail = Eigen::Vector3d::UnitX();
};

// The tangent basis of a unit rail direction d: u turns it about the axis, v tilts it.
std::pair<Eigen::Vector3d, Eigen::Vector3d> RailBasis(const Eigen::Vector3d& d) {
  Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(d);
  if (u.norm() < 1e-9) u = Eigen::Vector3d::UnitY();  // a vertical rail: any normal will do
  u.normalize();
  return {u, d.cross(u)};
}

// One pair's six whitened residuals against the rig perturbed by (offset, omega, rail):
// rotation log(R_measured R_predicted^T), and the unit translations' difference.
struct PairResidual {
  PairResidual(const RigMotionPair& pair, const GaugeRig& rig, double height_mm,
               const Eigen::Matrix3d& rotation_whitening, double translation_whitening)
      : pair(pair),
        rig(rig),
        height_mm(height_mm),
        rotation_whitening(rotation_whitening),
        translation_whitening(translation_whitening) {
    std::tie(rail_u, rail_v) = RailBasis(rig.rail);
  }

  template <typename T>
  bool operator()(const T* offset, const T* omega, const T* rail, T* residual) const {
    Matrix3<T> turn;
    ceres::AngleAxisToRotationMatrix(omega, turn.data());  // both column-major
    const Matrix3<T> Rc = turn * rig.camera_rotation.cast<T>();
    const Vector3<T> d =
        (rig.rail.cast<T>() + rail[0] * rail_u.cast<T>() + rail[1] * rail_v.cast<T>()).normalized();
    const Vector3<T> F0(offset[0], T(0), T(height_mm));
    const Matrix3<T> Za = RotZ<T>(pair.turntable_a_rad), Zb = RotZ<T>(pair.turntable_b_rad);
    const Matrix3<T> Ra = Za * Rc, Rb = Zb * Rc;
    const Vector3<T> Fa = T(pair.rail_a_mm) * d + Za * F0;
    const Vector3<T> Fb = T(pair.rail_b_mm) * d + Zb * F0;
    const Vector3<T> t = Ra.transpose() * (Fb - Fa);
    const T norm = t.norm();
    if (!(norm > T(1e-12))) return false;  // no predicted baseline: no direction to compare
    const Matrix3<T> error = pair.R.cast<T>() * (Rb.transpose() * Ra).transpose();
    Vector3<T> log;
    ceres::RotationMatrixToAngleAxis(error.data(), log.data());
    Eigen::Map<Vector3<T>> rotation_residual(residual), translation_residual(residual + 3);
    rotation_residual = rotation_whitening.cast<T>() * log;
    translation_residual = T(translation_whitening) * (t / norm - pair.t.cast<T>());
    return true;
  }

  RigMotionPair pair;
  GaugeRig rig;
  double height_mm;
  Eigen::Matrix3d rotation_whitening;
  double translation_whitening;
  Eigen::Vector3d rail_u, rail_v;
};

// The pairs expressed for the fit: readings and measurements are frame-free, so only the
// whitening is computed here (sqrt of the information, scaled by 1 / sqrt(variance factor)).
struct Whitening {
  std::vector<Eigen::Matrix3d> rotation;
  std::vector<double> translation;
};

Whitening WhiteningOf(const std::vector<RigMotionPair>& pairs) {
  Whitening w;
  for (const RigMotionPair& p : pairs) {
    const Eigen::Matrix3d information = p.rotation_covariance.inverse();
    w.rotation.push_back(information.llt().matrixU());
    // sigma_translation is the RMS angle over both tangent directions: sigma / sqrt(2) each.
    w.translation.push_back(std::sqrt(2.0) / p.sigma_translation_rad);
  }
  return w;
}

class FitProblem {
 public:
  FitProblem(const std::vector<RigMotionPair>& pairs, const GaugeRig& rig, double height_mm,
             const Whitening& whitening, double scale, double huber_scale) {
    ceres::Problem::Options options;
    problem_ = std::make_unique<ceres::Problem>(options);
    for (size_t i = 0; i < pairs.size(); ++i) {
      auto* cost = new ceres::AutoDiffCostFunction<PairResidual, 6, 1, 3, 2>(
          new PairResidual(pairs[i], rig, height_mm, whitening.rotation[i] / scale,
                           whitening.translation[i] / scale));
      ceres::LossFunction* loss = huber_scale > 0 ? new ceres::HuberLoss(huber_scale) : nullptr;
      problem_->AddResidualBlock(cost, loss, &offset_, omega_.data(), rail_.data());
    }
    offset_ = rig.offset_mm;
  }

  ceres::Solver::Summary Solve(int max_iterations) {
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = max_iterations;
    options.num_threads = 1;
    options.function_tolerance = 1e-12;
    options.parameter_tolerance = 1e-12;
    options.gradient_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(options, problem_.get(), &summary);
    return summary;
  }

  // The rig with the solved perturbation folded in (so that the next problem starts at zero).
  GaugeRig Folded(const GaugeRig& rig) const {
    GaugeRig out = rig;
    out.offset_mm = offset_;
    Eigen::Matrix3d turn;
    ceres::AngleAxisToRotationMatrix(omega_.data(), turn.data());
    out.camera_rotation = turn * rig.camera_rotation;
    const auto [u, v] = RailBasis(rig.rail);
    out.rail = (rig.rail + rail_[0] * u + rail_[1] * v).normalized();
    return out;
  }

  // Each pair's squared whitened residual norm (no loss applied).
  std::vector<double> SquaredNorms() {
    ceres::Problem::EvaluateOptions options;
    options.apply_loss_function = false;
    std::vector<double> residuals;
    problem_->Evaluate(options, nullptr, &residuals, nullptr, nullptr);
    std::vector<double> norms(residuals.size() / 6);
    for (size_t i = 0; i < norms.size(); ++i) {
      norms[i] = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(&residuals[6 * i]).squaredNorm();
    }
    return norms;
  }

  // The Jacobian of the six parameters, columns scaled to unit norm (mm and radians differ by
  // orders of magnitude), and the original columns' norms.
  Eigen::MatrixXd ScaledJacobian(Eigen::VectorXd* norms) {
    ceres::Problem::EvaluateOptions options;
    options.parameter_blocks = Blocks();
    ceres::CRSMatrix crs;
    problem_->Evaluate(options, nullptr, nullptr, nullptr, &crs);
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
    for (int r = 0; r < crs.num_rows; ++r) {
      for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
    }
    *norms = J.colwise().norm().transpose();
    for (int c = 0; c < J.cols(); ++c) {
      if ((*norms)[c] > 0.0) J.col(c) /= (*norms)[c];
    }
    return J;
  }

  bool Covariance(Eigen::Matrix<double, 6, 6>* out) {
    ceres::Covariance::Options options;
    options.algorithm_type = ceres::DENSE_SVD;  // six parameters: exact, and it sees rank
    ceres::Covariance covariance(options);
    const std::vector<const double*> blocks = {&offset_, omega_.data(), rail_.data()};
    if (!covariance.Compute(blocks, problem_.get())) return false;
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> row_major;
    if (!covariance.GetCovarianceMatrix(blocks, row_major.data())) return false;
    *out = row_major;
    return true;
  }

 private:
  std::vector<double*> Blocks() { return {&offset_, omega_.data(), rail_.data()}; }

  std::unique_ptr<ceres::Problem> problem_;
  double offset_ = 0.0;
  std::array<double, 3> omega_{};
  std::array<double, 2> rail_{};
};

void CheckPair(const RigMotionPair& p, size_t index) {
  const auto fail = [&](const std::string& what) {
    std::ostringstream out;
    out << "rig model fit: pair " << index << ": " << what;
    throw std::invalid_argument(out.str());
  };
  if (!std::isfinite(p.rail_a_mm) || !std::isfinite(p.rail_b_mm) ||
      !std::isfinite(p.turntable_a_rad) || !std::isfinite(p.turntable_b_rad)) {
    fail("the rig readings must be finite");
  }
  if (!p.R.allFinite() || (p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      p.R.determinant() < 0) {
    fail("R must be a rotation matrix");
  }
  if (!p.t.allFinite() || std::abs(p.t.norm() - 1.0) > kUnitTolerance) {
    std::ostringstream out;
    out << "t must be a unit vector (the images give a direction), got |t| = " << p.t.norm();
    fail(out.str());
  }
  Eigen::LLT<Eigen::Matrix3d> llt(p.rotation_covariance);
  if (!p.rotation_covariance.allFinite() || llt.info() != Eigen::Success ||
      !(p.rotation_covariance - p.rotation_covariance.transpose()).isZero(1e-12)) {
    fail("rotation_covariance must be symmetric positive definite");
  }
  if (!(p.sigma_translation_rad > 0.0) || !std::isfinite(p.sigma_translation_rad)) {
    fail("sigma_translation_rad must be > 0");
  }
}

// The gauge frame's axes (columns) in the base frame: x = viewpoint direction, z = axis.
Eigen::Matrix3d GaugeFrame(const RigGauge& gauge) {
  if (!gauge.turntable_axis.allFinite() || gauge.turntable_axis.norm() < 1e-12 ||
      !gauge.turntable_point_mm.allFinite() || !gauge.viewpoint_direction.allFinite() ||
      !std::isfinite(gauge.viewpoint_height_mm)) {
    throw std::invalid_argument(
        "rig model fit: the gauge needs a non-zero turntable axis and finite values");
  }
  const Eigen::Vector3d z = gauge.turntable_axis.normalized();
  Eigen::Vector3d x = gauge.viewpoint_direction - gauge.viewpoint_direction.dot(z) * z;
  if (x.norm() < 1e-6 * std::max(1.0, gauge.viewpoint_direction.norm())) {
    throw std::invalid_argument(
        "rig model fit: the viewpoint direction must not lie along the turntable axis (it "
        "fixes the direction about the axis in which the viewpoint lies)");
  }
  x.normalize();
  Eigen::Matrix3d G;
  G << x, z.cross(x), z;
  return G;
}

RigModelFit Undetermined(std::vector<std::string> names, std::string why, size_t n) {
  RigModelFit fit;
  fit.determined = false;
  fit.undetermined = std::move(names);
  fit.message = std::move(why);
  fit.num_pairs = static_cast<int>(n);
  return fit;
}

std::vector<std::string> AllParameters() {
  return {kRigModelParameterNames.begin(), kRigModelParameterNames.end()};
}

// The explicit degenerate cases, named in words (before any number is computed).
std::optional<RigModelFit> DegenerateSweep(const std::vector<RigMotionPair>& pairs,
                                           const RigModelFitOptions& options) {
  std::vector<Eigen::Vector2d> poses;
  const auto add = [&](double s, double theta) {
    for (const auto& p : poses) {
      if (std::abs(p[0] - s) < options.min_rail_step_mm &&
          std::abs(p[1] - theta) < options.min_turntable_step_rad)
        return;
    }
    poses.emplace_back(s, theta);
  };
  bool turned = false, slid = false;
  for (const RigMotionPair& p : pairs) {
    add(p.rail_a_mm, p.turntable_a_rad);
    add(p.rail_b_mm, p.turntable_b_rad);
    turned |= std::abs(p.turntable_b_rad - p.turntable_a_rad) >= options.min_turntable_step_rad;
    slid |= std::abs(p.rail_b_mm - p.rail_a_mm) >= options.min_rail_step_mm;
  }
  if (poses.size() < 3) {
    return Undetermined(AllParameters(),
                        "too few poses: " + std::to_string(poses.size()) +
                            " distinct rig positions; at least 3 are needed, over two rail "
                            "positions and two turntable angles",
                        pairs.size());
  }
  if (!turned) {
    return Undetermined(AllParameters(),
                        "the turntable never turned between the frames of a pair: nothing "
                        "relative to its axis is determined (the viewpoint offset, the camera "
                        "orientation, and so the rail direction in the base frame); only the "
                        "rail's direction in the camera frame is",
                        pairs.size());
  }
  if (!slid) {
    return Undetermined(
        {"viewpoint_offset_mm", "rail_azimuth", "rail_tilt"},
        "the rail never moved between the frames of a pair: its direction is undetermined, "
        "and since the images give translations as directions only, so is the scale of the "
        "viewpoint offset (mm)",
        pairs.size());
  }
  return std::nullopt;
}

// Linear AX = XB start: the axis in the camera frame, then (d, F0) in the camera frame from
// t_ij x (ds M d_c + N F_c) = 0, and the rotation that puts them into the gauge frame.
GaugeRig Initialise(const std::vector<RigMotionPair>& pairs, const Whitening& whitening,
                    const RigModelFitOptions& options) {
  // R_ij = Rot(a_c, theta_a - theta_b), so its rotation vector is (theta_a - theta_b) a_c.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const RigMotionPair& p : pairs) {
    const double step = p.turntable_a_rad - p.turntable_b_rad;
    if (std::abs(step) < options.min_turntable_step_rad) continue;
    const Eigen::AngleAxisd turn(p.R);
    sum += step * turn.angle() * turn.axis();
  }
  const Eigen::Vector3d axis_c = sum.normalized();
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * pairs.size() + 1, 6);
  for (size_t i = 0; i < pairs.size(); ++i) {
    const RigMotionPair& p = pairs[i];
    const Eigen::Matrix3d M = RotAbout(axis_c, -p.turntable_a_rad);
    const Eigen::Matrix3d N =
        RotAbout(axis_c, p.turntable_b_rad - p.turntable_a_rad) - Eigen::Matrix3d::Identity();
    Eigen::Matrix3d cross;
    cross << 0, -p.t.z(), p.t.y(), p.t.z(), 0, -p.t.x(), -p.t.y(), p.t.x(), 0;
    const double w = whitening.translation[i];
    A.block<3, 3>(3 * i, 0) = w * cross * (p.rail_b_mm - p.rail_a_mm) * M;
    A.block<3, 3>(3 * i, 3) = w * cross * N;
  }
  // F_c's component along the axis is invisible (N kills it): pin it to zero.
  A.block<1, 3>(3 * pairs.size(), 3) = A.norm() * axis_c.transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  Eigen::VectorXd x = svd.matrixV().col(5);
  x /= x.head<3>().norm();  // |d| = 1: the rail's millimetres set the scale
  double agreement = 0.0;
  for (const RigMotionPair& p : pairs) {
    const Eigen::Vector3d predicted =
        (p.rail_b_mm - p.rail_a_mm) * RotAbout(axis_c, -p.turntable_a_rad) * x.head<3>() +
        (RotAbout(axis_c, p.turntable_b_rad - p.turntable_a_rad) - Eigen::Matrix3d::Identity()) *
            x.tail<3>();
    agreement += p.t.dot(predicted);
  }
  if (agreement < 0) x = -x;
  const Eigen::Vector3d rail_c = x.head<3>(), viewpoint_c = x.tail<3>();
  Eigen::Vector3d radial_c = viewpoint_c - viewpoint_c.dot(axis_c) * axis_c;
  if (radial_c.norm() < 1e-9) radial_c = axis_c.unitOrthogonal();  // on the axis: rank check
  GaugeRig rig;
  rig.offset_mm = radial_c.norm();
  radial_c.normalize();
  Eigen::Matrix3d C;  // camera-frame images of the gauge axes
  C << radial_c, axis_c.cross(radial_c), axis_c;
  rig.camera_rotation = C.transpose();  // camera -> gauge: maps C's columns to x, y, z
  rig.rail = (rig.camera_rotation * rail_c).normalized();
  return rig;
}

void Residuals(const std::vector<RigMotionPair>& pairs, const GaugeRig& rig, double height_mm,
               RigModelFit* fit) {
  double rotation = 0.0, translation = 0.0;
  for (const RigMotionPair& p : pairs) {
    const Eigen::Matrix3d Za = RotZ<double>(p.turntable_a_rad);
    const Eigen::Matrix3d Zb = RotZ<double>(p.turntable_b_rad);
    const Eigen::Vector3d F0(rig.offset_mm, 0.0, height_mm);
    const Eigen::Matrix3d Ra = Za * rig.camera_rotation, Rb = Zb * rig.camera_rotation;
    const Eigen::Vector3d t =
        Ra.transpose() * (p.rail_b_mm * rig.rail + Zb * F0 - p.rail_a_mm * rig.rail - Za * F0);
    const double r = Eigen::AngleAxisd(p.R * (Rb.transpose() * Ra).transpose()).angle();
    const double c = std::clamp(t.normalized().dot(p.t), -1.0, 1.0);
    rotation += r * r;
    translation += std::acos(c) * std::acos(c);
  }
  const double n = static_cast<double>(pairs.size());
  fit->rms_rotation_residual_deg = std::sqrt(rotation / n) * kDegPerRad;
  fit->rms_translation_residual_deg = std::sqrt(translation / n) * kDegPerRad;
}

}  // namespace

void RigModelFitOptions::Check() const {
  if (!(huber_scale > 0.0) || max_iterations < 1 || !(min_turntable_step_rad > 0.0) ||
      !(min_rail_step_mm > 0.0) || !(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    throw std::invalid_argument(
        "RigModelFitOptions: huber_scale, min steps > 0, max_iterations >= 1, rank_tolerance "
        "in (0, 1)");
  }
}

RigModelFit FitRigModel(const std::vector<RigMotionPair>& pairs, const RigGauge& gauge,
                        const RigModelFitOptions& options) {
  options.Check();
  const Eigen::Matrix3d G = GaugeFrame(gauge);
  for (size_t i = 0; i < pairs.size(); ++i) CheckPair(pairs[i], i);
  if (std::optional<RigModelFit> degenerate = DegenerateSweep(pairs, options)) {
    return *degenerate;
  }
  const Whitening whitening = WhiteningOf(pairs);
  const double h = gauge.viewpoint_height_mm;
  GaugeRig rig = Initialise(pairs, whitening, options);

  // 1: with the pairs' own covariances, for the common variance factor: the median of the
  // pairs' chi-square values (5 degrees of freedom each: 3 of rotation, 2 of direction) over
  // chi-square(5)'s median, which a few wild pairs cannot inflate.
  RigModelFit fit;
  fit.num_pairs = static_cast<int>(pairs.size());
  FitProblem first(pairs, rig, h, whitening, 1.0, options.huber_scale);
  fit.iterations = first.Solve(options.max_iterations).iterations.size();
  rig = first.Folded(rig);
  std::vector<double> chi2 = FitProblem(pairs, rig, h, whitening, 1.0, 0.0).SquaredNorms();
  std::nth_element(chi2.begin(), chi2.begin() + chi2.size() / 2, chi2.end());
  constexpr double kChiSquare5Median = 4.35146;
  fit.variance_factor = std::max(chi2[chi2.size() / 2] / kChiSquare5Median, 1e-12);
  const double scale = std::sqrt(fit.variance_factor);
  // 2: again, with the covariances scaled by it.
  FitProblem robust(pairs, rig, h, whitening, scale, options.huber_scale);
  fit.iterations += robust.Solve(options.max_iterations).iterations.size();
  rig = robust.Folded(rig);
  // 3: at the answer, zero perturbation: rank and covariance on the six tangent coordinates.
  FitProblem at(pairs, rig, h, whitening, scale, options.huber_scale);
  Eigen::VectorXd norms;
  const Eigen::MatrixXd J = at.ScaledJacobian(&norms);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  std::vector<std::string> undetermined;
  for (int k = 0; k < kRigModelParameters; ++k) {
    const bool null_direction = !(s[k] > options.rank_tolerance * s[0]);
    for (int c = 0; c < kRigModelParameters; ++c) {
      const bool involved = null_direction && std::abs(svd.matrixV()(c, k)) > 0.2;
      const bool unused = !(norms[c] > 0.0);
      const std::string& name = kRigModelParameterNames[c];
      if ((involved || unused) &&
          std::find(undetermined.begin(), undetermined.end(), name) == undetermined.end()) {
        undetermined.push_back(name);
      }
    }
  }
  if (!undetermined.empty() || !at.Covariance(&fit.covariance)) {
    if (undetermined.empty()) undetermined = AllParameters();
    return Undetermined(undetermined,
                        "the poses do not determine every parameter (the fit's Jacobian is "
                        "rank-deficient): add poses that move both the rail and the turntable",
                        pairs.size());
  }
  fit.determined = true;
  fit.sigma = fit.covariance.diagonal().cwiseSqrt();
  fit.viewpoint_offset_mm = rig.offset_mm;
  fit.viewpoint_mm = gauge.turntable_point_mm + G * Eigen::Vector3d(rig.offset_mm, 0.0, h);
  fit.camera_rotation = G * rig.camera_rotation;
  fit.rail_direction = G * rig.rail;
  Residuals(pairs, rig, h, &fit);
  return fit;
}

}  // namespace omnipolar
