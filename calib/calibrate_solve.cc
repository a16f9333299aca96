#include "calib/calibrate_solve.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <memory>
#include <sstream>
#include <type_traits>

#include "calib/calibrate_residual.h"
#include "geometry/check.h"
#include "geometry/mirror_models.h"

namespace omnipolar {

PoseParams PoseParamsFrom(const BoardPose& pose) {
  PoseParams p{};
  ceres::RotationMatrixToAngleAxis(pose.R.data(), p.data());  // Eigen is column-major
  for (int i = 0; i < 3; ++i) p[3 + i] = pose.t[i];
  return p;
}

BoardPose BoardPoseFrom(const PoseParams& p) {
  BoardPose pose;
  ceres::AngleAxisToRotationMatrix(p.data(), pose.R.data());
  pose.t = Eigen::Vector3d(p[3], p[4], p[5]);
  return pose;
}

namespace {

std::string MirrorName(ModelId model, int k) {
  if (model == ModelId::kUnified) return "xi";
  if (model == ModelId::kParabolic) return "b_mm";
  return k == 0 ? "a_mm" : "b_mm";
}

// Keeps the mirror parameters where the model is defined: b > 0, b < a for the ellipse, xi > 0.
void BoundMirror(ModelId model, double* intrinsics, ceres::Problem* problem) {
  const double a = intrinsics[kMirror0];
  switch (model) {
    case ModelId::kHyperbolic:
      problem->SetParameterLowerBound(intrinsics, kMirror1, 1e-6 * a);
      break;
    case ModelId::kElliptic:
      problem->SetParameterLowerBound(intrinsics, kMirror1, 1e-6 * a);
      problem->SetParameterUpperBound(intrinsics, kMirror1, (1.0 - 1e-9) * a);
      break;
    case ModelId::kUnified:
      problem->SetParameterLowerBound(intrinsics, kMirror0, 1e-9);
      break;
    case ModelId::kParabolic:
      break;
  }
}

}  // namespace

ceres::LossFunction* MakeLoss(CalibrationLoss loss, double scale_px) {
  switch (loss) {
    case CalibrationLoss::kHuber:
      return new ceres::HuberLoss(scale_px);
    case CalibrationLoss::kCauchy:
      return new ceres::CauchyLoss(scale_px);
    case CalibrationLoss::kSquared:
      break;
  }
  return nullptr;
}

void AddRimResiduals(ModelId model, const RimObservation& rim, CalibrationLoss loss,
                     double scale_px, double* K, ceres::Problem* problem) {
  VisitModel(model, [&](auto m) {
    using Model = decltype(m);
    if constexpr (!std::is_same_v<Model, UnifiedModel>) {
      for (int k = 0; k < kRimSamples; ++k) {
        auto* cost = new ceres::AutoDiffCostFunction<RimResidual<Model>, 1, kNumIntrinsics>(
            new RimResidual<Model>(rim, 2.0 * M_PI * k / kRimSamples));
        problem->AddResidualBlock(cost, MakeLoss(loss, scale_px), K);
      }
    }
  });
}

RimFit RimResidualsAt(ModelId model, const RimObservation& rim, const IntrinsicParams& K) {
  RimFit fit;
  VisitModel(model, [&](auto m) {
    using Model = decltype(m);
    if constexpr (!std::is_same_v<Model, UnifiedModel>) {
      for (int k = 0; k < kRimSamples; ++k) {
        double e = 0.0;
        if (RimResidual<Model>(rim, 2.0 * M_PI * k / kRimSamples)(K.data(), &e)) {
          fit.sum2 += e * e;
          ++fit.count;
        }
      }
    }
  });
  return fit;
}

std::string IntrinsicName(ModelId model, int k) {
  static const char* kNames[] = {"fx",         "fy",         "skew", "cx", "cy", "",  "",
                                 "tilt_x_rad", "tilt_y_rad", "k1",   "k2", "p1", "p2"};
  if (k == kMirror0 || k == kMirror1) return MirrorName(model, k - kMirror0);
  return kNames[k];
}

// The columns are scaled to unit norm first: pixels, millimetres and
// radians differ by 1e6 in scale, which alone would make the unscaled J^T J look singular.
Eigen::MatrixXd IntrinsicsCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                     int n_intrinsics) {
  ceres::Problem::EvaluateOptions options;
  options.parameter_blocks = blocks;
  ceres::CRSMatrix crs;
  if (!problem->Evaluate(options, nullptr, nullptr, nullptr, &crs)) return {};
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
  }
  const Eigen::VectorXd norms = J.colwise().norm();
  if (!(norms.minCoeff() > 0.0)) return {};  // a parameter no residual depends on
  const Eigen::MatrixXd Js = J * norms.cwiseInverse().asDiagonal();
  // The normal matrix of the scaled columns (a dense SVD of J itself costs 100x more).
  const Eigen::MatrixXd N = Js.transpose() * Js;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(N);
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  // Scaled, a well-posed calibration has a condition number below ~1e6 (1e12 on N); 1e-20
  // flags a gauge freedom left open.
  if (!(lambda(0) > 1e-20 * lambda(lambda.size() - 1))) return {};
  const Eigen::MatrixXd V = eig.eigenvectors().topRows(n_intrinsics);
  const Eigen::MatrixXd Cs = V * lambda.cwiseInverse().asDiagonal() * V.transpose();
  const Eigen::VectorXd d = norms.head(n_intrinsics).cwiseInverse();
  return d.asDiagonal() * Cs * d.asDiagonal();
}

BoardView CleanView(const BoardView& view, int index) {
  if (view.board_mm.rows() != view.corners_px.rows()) {
    std::ostringstream out;
    out << "view " << index << ": board_mm has " << view.board_mm.rows()
        << " rows but corners_px has " << view.corners_px.rows();
    ThrowInvalid(out.str());
  }
  const double size = std::max(1.0, view.board_mm.leftCols<2>().cwiseAbs().maxCoeff());
  if (view.board_mm.col(2).cwiseAbs().maxCoeff() > 1e-9 * size) {
    std::ostringstream out;
    out << "view " << index << ": the board must be planar with Z = 0 (mm), got |Z| up to "
        << view.board_mm.col(2).cwiseAbs().maxCoeff();
    ThrowInvalid(out.str());
  }
  BoardView clean;
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < view.board_mm.rows(); ++i) {
    if (view.board_mm.row(i).allFinite() && view.corners_px.row(i).allFinite()) keep.push_back(i);
  }
  clean.board_mm.resize(keep.size(), 3);
  clean.corners_px.resize(keep.size(), 2);
  for (size_t k = 0; k < keep.size(); ++k) {
    clean.board_mm.row(k) = view.board_mm.row(keep[k]);
    clean.corners_px.row(k) = view.corners_px.row(keep[k]);
  }
  return clean;
}

bool CornerResiduals(ModelId model, const BoardView& view, const IntrinsicParams& intrinsics,
                     const PoseParams& pose, RowMatrixX2d* residuals) {
  residuals->resize(view.board_mm.rows(), 2);
  return VisitModel(model, [&](auto m) {
    using Model = decltype(m);
    for (Eigen::Index i = 0; i < view.board_mm.rows(); ++i) {
      const BoardCornerResidual<Model> f(view.corners_px.row(i).transpose(),
                                         view.board_mm.row(i).transpose());
      double r[2];
      if (!f(intrinsics.data(), pose.data(), r)) return false;
      residuals->row(i) << r[0], r[1];
    }
    return true;
  });
}

StageReport SolveBoards(const std::vector<BoardView>& views, const StageSettings& settings,
                        IntrinsicParams* intrinsics, std::vector<PoseParams>* poses) {
  ceres::Problem problem;
  double* K = intrinsics->data();
  VisitModel(settings.model, [&](auto m) {
    using Model = decltype(m);
    for (size_t v = 0; v < views.size(); ++v) {
      for (Eigen::Index i = 0; i < views[v].board_mm.rows(); ++i) {
        auto* cost =
            new ceres::AutoDiffCostFunction<BoardCornerResidual<Model>, 2, kNumIntrinsics, 6>(
                new BoardCornerResidual<Model>(views[v].corners_px.row(i).transpose(),
                                               views[v].board_mm.row(i).transpose()));
        problem.AddResidualBlock(cost, MakeLoss(settings.loss, settings.loss_scale_px), K,
                                 (*poses)[v].data());
      }
    }
  });
  if (settings.rim != nullptr) {
    AddRimResiduals(settings.model, *settings.rim, settings.loss, settings.loss_scale_px, K,
                    &problem);
  }
  std::vector<int> held;
  for (int k = 0; k < kNumIntrinsics; ++k) {
    const auto& f = settings.free_intrinsics;
    if (std::find(f.begin(), f.end(), k) == f.end()) held.push_back(k);
  }
  if (!held.empty()) {
    problem.SetManifold(K, new ceres::SubsetManifold(kNumIntrinsics, held));
  }
  BoundMirror(settings.model, K, &problem);

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;  // poses are independent given intrinsics
  options.max_num_iterations = settings.max_iterations;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  StageReport report;
  report.converged = summary.termination_type == ceres::CONVERGENCE;
  report.iterations = static_cast<int>(summary.iterations.size());
  report.message = summary.message;
  report.final_cost = summary.final_cost;
  if (settings.covariance && summary.IsSolutionUsable()) {
    std::vector<double*> blocks = {K};
    for (PoseParams& pose : *poses) blocks.push_back(pose.data());
    report.covariance =
        IntrinsicsCovariance(&problem, blocks, static_cast<int>(settings.free_intrinsics.size()));
  }
  return report;
}

}  // namespace omnipolar
