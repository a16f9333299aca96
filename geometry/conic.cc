#include "geometry/conic.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "geometry/check.h"

namespace omnipolar {
namespace {

// A central conic is moved to its centre only when its quadratic part is at least this share of
// the balanced matrix and its discriminant this far from zero; a near-parabolic conic, or one
// whose quadratic part is rounding, has a centre too far off to move it there.
constexpr double kCentralTolerance = 1e-6;
// Moving to the centre computes the constant term as a difference; below this fraction of the
// terms it came from, it is rounding and taken as zero (the conic passes through its centre).
constexpr double kCancellationTolerance = 1e-12;

// The conic in coordinates u = M u' that make it well conditioned: (u, v) scaled so that its
// quadratic, linear and constant parts are of one size and, for a central conic, the origin
// moved to its centre. Affine, so the type is kept; B = M^T S M at unit Frobenius norm.
struct Balanced {
  Eigen::Matrix3d B;
  Eigen::Matrix3d M;
};

// The scale at which the larger of the quadratic (q s^2) and linear (l s) parts meets the
// constant c: a part that is only rounding stays small instead of being blown up.
double BalancingScale(const Eigen::Matrix3d& S) {
  const double q = S.topLeftCorner<2, 2>().norm();
  const double l = S.col(2).head<2>().norm();
  const double c = std::abs(S(2, 2));
  double s = 1.0;
  if (c > 0.0) {
    s = std::min(q > 0.0 ? std::sqrt(c / q) : INFINITY, l > 0.0 ? c / l : INFINITY);
  } else if (q > 0.0 && l > 0.0) {
    s = l / q;
  }
  return s > 0.0 && std::isfinite(s) ? s : 1.0;
}

// S in the coordinates u = diag(s, s, 1) u', at unit norm; M accumulates the change.
void Rescale(Eigen::Matrix3d* S, Eigen::Matrix3d* M) {
  const double s = BalancingScale(*S);
  const Eigen::Vector3d d(s, s, 1.0);
  *S = d.asDiagonal() * *S * d.asDiagonal();
  *S /= S->norm();
  *M = *M * d.asDiagonal();
}

Balanced Balance(const Eigen::Matrix3d& A) {
  CheckFinite(A, "conic A");
  Eigen::Matrix3d S = 0.5 * (A + A.transpose());
  if (!(S.norm() > 0.0)) ThrowInvalid("conic A must be non-zero, got the zero matrix");
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  Rescale(&S, &M);
  const Eigen::Matrix2d S22 = S.topLeftCorner<2, 2>();
  if (S22.norm() > kCentralTolerance &&
      std::abs(2.0 * S22.determinant()) > kCentralTolerance * S22.squaredNorm()) {
    const Eigen::Vector2d centre = -S22.inverse() * S.col(2).head<2>();
    const double cancelled = std::abs(centre.dot(S22 * centre)) +
                             2.0 * std::abs(centre.dot(S.col(2).head<2>())) + std::abs(S(2, 2));
    Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
    T.col(2).head<2>() = centre;
    S = T.transpose() * S * T;
    S(0, 2) = S(1, 2) = S(2, 0) = S(2, 1) = 0.0;  // zero at the centre, up to rounding
    if (std::abs(S(2, 2)) <= kCancellationTolerance * cancelled) S(2, 2) = 0.0;
    M = M * T;
    Rescale(&S, &M);
  }
  return {S, M};
}

}  // namespace

std::string_view ConicKindName(ConicKind kind) {
  switch (kind) {
    case ConicKind::kEllipse:
      return "ellipse";
    case ConicKind::kHyperbola:
      return "hyperbola";
    case ConicKind::kParabola:
      return "parabola";
    case ConicKind::kLine:
      return "line";
    case ConicKind::kEmpty:
      break;
  }
  return "empty";
}

ConicKind ClassifyConic(const Eigen::Matrix3d& A, double rtol) {
  if (!(rtol > 0.0 && rtol < 1.0)) {
    ThrowInvalid("rtol must be in (0, 1), got " + std::to_string(rtol));
  }
  const Eigen::Matrix3d B = Balance(A).B;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(B);
  // Eigenvalues ordered by magnitude: small, middle, large.
  Eigen::Vector3d lambda = eigen.eigenvalues();
  std::sort(lambda.data(), lambda.data() + 3,
            [](double x, double y) { return std::abs(x) < std::abs(y); });
  const double largest = std::abs(lambda(2));
  if (std::abs(lambda(0)) <= rtol * largest) {
    if (std::abs(lambda(1)) <= rtol * largest) {
      // A double line; the line at infinity alone has no finite points.
      Eigen::Index k;
      eigen.eigenvalues().cwiseAbs().maxCoeff(&k);
      const Eigen::Vector3d l = eigen.eigenvectors().col(k);
      return l.head<2>().norm() > rtol ? ConicKind::kLine : ConicKind::kEmpty;
    }
    // Two real lines when the two eigenvalues left differ in sign, else one real point.
    return lambda(1) * lambda(2) < 0.0 ? ConicKind::kLine : ConicKind::kEmpty;
  }
  const Eigen::Matrix2d B22 = B.topLeftCorner<2, 2>();
  const double discriminant = 2.0 * B22.determinant() / B22.squaredNorm();
  if (std::abs(discriminant) <= rtol) return ConicKind::kParabola;
  if (discriminant < 0.0) return ConicKind::kHyperbola;
  // An ellipse has real points only when det(B) and trace(B22) differ in sign.
  return B.determinant() * B22.trace() < 0.0 ? ConicKind::kEllipse : ConicKind::kEmpty;
}

Eigen::VectorXd ConicDistance(const Eigen::Matrix3d& A, const Eigen::Ref<const RowMatrixX2d>& u) {
  const Balanced balanced = Balance(A);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(balanced.B);
  const Eigen::Vector3d abs_lambda = eigen.eigenvalues().cwiseAbs();
  Eigen::Index k;
  const double largest = abs_lambda.maxCoeff(&k);
  int small = 0;
  for (int i = 0; i < 3; ++i) small += abs_lambda(i) <= kConicTolerance * largest;
  const bool double_line = small >= 2;

  // B ~ M^T S M: B's line l_B is the line M^-T l_B of S.
  const Eigen::Vector3d line = balanced.M.transpose().inverse() * eigen.eigenvectors().col(k);
  const Eigen::Matrix3d S = 0.5 * (A + A.transpose()) / A.norm();

  Eigen::VectorXd out(u.rows());
  for (Eigen::Index i = 0; i < u.rows(); ++i) {
    const Eigen::Vector3d p(u(i, 0), u(i, 1), 1.0);
    if (double_line) {
      out(i) = std::abs(line.dot(p)) / line.head<2>().norm();
      continue;
    }
    const Eigen::Vector3d Sp = S * p;
    out(i) = std::abs(p.dot(Sp)) / (2.0 * Sp.head<2>().norm());
  }
  return out;
}

}  // namespace omnipolar
