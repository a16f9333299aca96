#include "calib/rim_ellipse_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>

namespace omnipolar {
namespace {

Eigen::Matrix2d ShapeMatrix(const Eigen::Matrix<double, 5, 1>& p) {
  Eigen::Matrix2d S;
  S << p(2), p(3), p(3), p(4);
  return S;
}

struct Evaluation {
  Eigen::Matrix<double, 5, 5> JtWJ = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> JtWr = Eigen::Matrix<double, 5, 1>::Zero();
  double weighted_ss = 0.0, plain_ss = 0.0;
};

Evaluation Evaluate(const Eigen::Ref<const RowMatrixX2d>& points,
                    const Eigen::Matrix<double, 5, 1>& p, double huber_px) {
  Evaluation e;
  const Eigen::Vector2d c = p.head<2>();
  const Eigen::Matrix2d S = ShapeMatrix(p);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    double t;
    const double r = EllipseDistance(c, S, points.row(i).transpose(), &t);
    const double ct = std::cos(t), st = std::sin(t);
    const Eigen::Vector2d tangent = S * Eigen::Vector2d(-st, ct);
    const Eigen::Vector2d normal = Eigen::Vector2d(tangent.y(), -tangent.x()).normalized();
    // dx/dp columns: centre (I), s11 (cos t, 0), s12 (sin t, cos t), s22 (0, sin t).
    Eigen::Matrix<double, 5, 1> J;
    J << -normal.x(), -normal.y(), -normal.x() * ct, -(normal.x() * st + normal.y() * ct),
        -normal.y() * st;
    const double w = huber_px > 0.0 && std::abs(r) > huber_px ? huber_px / std::abs(r) : 1.0;
    e.JtWJ += w * J * J.transpose();
    e.JtWr += w * J * r;
    e.weighted_ss += w * r * r;
    e.plain_ss += r * r;
  }
  return e;
}

}  // namespace

double EllipseDistance(const Eigen::Vector2d& c, const Eigen::Matrix2d& S, const Eigen::Vector2d& p,
                       double* t_foot) {
  const Eigen::Vector2d q = S.inverse() * (p - c);
  double t = std::atan2(q.y(), q.x());
  // Newton on f(t) = (p - x(t)) . x'(t) = 0; the start (the point's "eccentric angle") is close
  // for points near the ellipse, the only ones fitted here.
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector2d u(std::cos(t), std::sin(t)), du(-u.y(), u.x());
    const Eigen::Vector2d d = p - c - S * u, x1 = S * du;
    const double f = d.dot(x1);
    const double df = -x1.squaredNorm() - d.dot(S * u);
    if (!(std::abs(df) > 0.0)) break;
    const double step = f / df;
    t -= step;
    if (std::abs(step) < 1e-12) break;
  }
  *t_foot = t;
  const Eigen::Vector2d u(std::cos(t), std::sin(t));
  const Eigen::Vector2d d = p - c - S * u;
  const Eigen::Vector2d tangent = S * Eigen::Vector2d(-u.y(), u.x());
  const Eigen::Vector2d outward(tangent.y(), -tangent.x());
  return d.dot(outward) >= 0.0 ? d.norm() : -d.norm();
}

std::optional<EllipseFit> GeometricEllipseFit(const Eigen::Ref<const RowMatrixX2d>& points,
                                              const Circle& start, double huber_px,
                                              int max_iterations) {
  const Eigen::Index n = points.rows();
  if (n < 6) return std::nullopt;
  Eigen::Matrix<double, 5, 1> p;
  p << start.center, start.radius, 0.0, start.radius;
  Evaluation e = Evaluate(points, p, huber_px);
  double lambda = 1e-3;
  EllipseFit fit;
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::Matrix<double, 5, 5> A = e.JtWJ;
    A.diagonal() *= 1.0 + lambda;
    const Eigen::Matrix<double, 5, 1> step = A.ldlt().solve(-e.JtWr);
    if (!step.allFinite()) return std::nullopt;
    const Eigen::Matrix<double, 5, 1> trial = p + step;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(ShapeMatrix(trial));
    Evaluation et;
    const bool valid = eig.eigenvalues().minCoeff() > 0.0;
    if (valid) et = Evaluate(points, trial, huber_px);
    fit.iterations = it + 1;
    if (valid && et.weighted_ss <= e.weighted_ss) {
      p = trial, e = et, lambda = std::max(lambda / 10.0, 1e-12);
      if (step.norm() < 1e-10 * (1.0 + start.radius)) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  const Eigen::FullPivLU<Eigen::Matrix<double, 5, 5>> lu(e.JtWJ);
  if (!lu.isInvertible()) return std::nullopt;
  fit.covariance = e.weighted_ss / static_cast<double>(n - 5) * lu.inverse();
  fit.rms_px = std::sqrt(e.plain_ss / static_cast<double>(n));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(ShapeMatrix(p));
  // Eigen sorts ascending: the last eigenvector is the major axis.
  const Eigen::Vector2d major = eig.eigenvectors().col(1);
  double angle = std::atan2(major.y(), major.x());
  if (angle <= -M_PI / 2) angle += M_PI;
  if (angle > M_PI / 2) angle -= M_PI;
  fit.ellipse = {p.head<2>(), eig.eigenvalues()(1), eig.eigenvalues()(0), angle};
  return fit;
}

}  // namespace omnipolar
