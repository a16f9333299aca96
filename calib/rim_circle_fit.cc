#include "calib/rim_circle_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <random>

namespace omnipolar {

std::optional<Circle> KasaCircle(const Eigen::Ref<const RowMatrixX2d>& points) {
  const Eigen::Index n = points.rows();
  if (n < 3) return std::nullopt;
  // Centred on the mean so that the normal equations stay well conditioned at large pixels.
  const Eigen::Vector2d mean = points.colwise().mean().transpose();
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector2d p = points.row(i).transpose() - mean;
    const Eigen::Vector3d a(p.x(), p.y(), 1.0);
    AtA += a * a.transpose();
    Atb -= a * p.squaredNorm();
  }
  // Collinear points make the normal matrix singular; refuse them rather than return a circle
  // of enormous radius.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(AtA);
  if (!(eig.eigenvalues()(0) > 1e-12 * eig.eigenvalues()(2))) return std::nullopt;
  const Eigen::Vector3d s = AtA.ldlt().solve(Atb);
  if (!s.allFinite()) return std::nullopt;
  const Eigen::Vector2d c(-s(0) / 2.0, -s(1) / 2.0);
  const double r2 = c.squaredNorm() - s(2);
  if (!(r2 > 0.0)) return std::nullopt;
  return Circle{c + mean, std::sqrt(r2)};
}

std::optional<Circle> CircleThrough(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                    const Eigen::Vector2d& c) {
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double d = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  if (std::abs(d) < 1e-9 * ab.squaredNorm() * ac.norm() + 1e-300) return std::nullopt;
  const double ab2 = ab.squaredNorm(), ac2 = ac.squaredNorm();
  const Eigen::Vector2d off((ac.y() * ab2 - ab.y() * ac2) / d, (ab.x() * ac2 - ac.x() * ab2) / d);
  return Circle{a + off, off.norm()};
}

std::optional<Circle> RansacCircle(const Eigen::Ref<const RowMatrixX2d>& points,
                                   double threshold_px, double min_radius, double max_radius,
                                   int iterations, unsigned seed, std::vector<char>* inliers) {
  const int n = static_cast<int>(points.rows());
  if (n < 3) return std::nullopt;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::optional<Circle> best;
  int best_count = 0;
  for (int it = 0; it < iterations; ++it) {
    const int i = pick(rng), j = pick(rng), k = pick(rng);
    if (i == j || j == k || i == k) continue;
    const auto c = CircleThrough(points.row(i).transpose(), points.row(j).transpose(),
                                 points.row(k).transpose());
    if (!c || c->radius < min_radius || c->radius > max_radius) continue;
    int count = 0;
    for (int m = 0; m < n; ++m) {
      const double r = (points.row(m).transpose() - c->center).norm() - c->radius;
      count += std::abs(r) < threshold_px;
    }
    if (count > best_count) best_count = count, best = c;
  }
  if (!best) return std::nullopt;
  inliers->assign(n, 0);
  for (int m = 0; m < n; ++m) {
    const double r = (points.row(m).transpose() - best->center).norm() - best->radius;
    (*inliers)[m] = std::abs(r) < threshold_px;
  }
  return best;
}

std::optional<CircleFit> GeometricCircleFit(const Eigen::Ref<const RowMatrixX2d>& points,
                                            const Circle& start, double huber_px,
                                            int max_iterations) {
  const Eigen::Index n = points.rows();
  if (n < 4) return std::nullopt;
  CircleFit fit;
  fit.circle = start;
  Eigen::Matrix3d JtWJ;
  double weighted_ss = 0.0, plain_ss = 0.0;
  for (int it = 0; it <= max_iterations; ++it) {
    JtWJ.setZero();
    Eigen::Vector3d JtWr = Eigen::Vector3d::Zero();
    weighted_ss = plain_ss = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector2d d = points.row(i).transpose() - fit.circle.center;
      const double dist = d.norm();
      if (!(dist > 0.0)) continue;
      const double r = dist - fit.circle.radius;
      const double w = huber_px > 0.0 && std::abs(r) > huber_px ? huber_px / std::abs(r) : 1.0;
      const Eigen::Vector3d J(-d.x() / dist, -d.y() / dist, -1.0);  // d r / d (cx, cy, R)
      JtWJ += w * J * J.transpose();
      JtWr += w * J * r;
      weighted_ss += w * r * r;
      plain_ss += r * r;
    }
    if (it == max_iterations) break;
    const Eigen::Vector3d step = JtWJ.ldlt().solve(-JtWr);
    if (!step.allFinite()) return std::nullopt;
    fit.circle.center += step.head<2>();
    fit.circle.radius += step(2);
    fit.iterations = it + 1;
    if (step.norm() < 1e-10 * (1.0 + fit.circle.radius)) {
      max_iterations = it + 1;  // one more pass evaluates J and residuals at the solution
    }
  }
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(JtWJ);
  if (!lu.isInvertible() || !(fit.circle.radius > 0.0)) return std::nullopt;
  fit.covariance = weighted_ss / static_cast<double>(n - 3) * lu.inverse();
  fit.rms_px = std::sqrt(plain_ss / static_cast<double>(n));
  return fit;
}

}  // namespace omnipolar
