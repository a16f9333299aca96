// Conics in pixel coordinates, u^T A u = 0 with u = (u, v, 1): classification and distance.
#pragma once

#include <Eigen/Core>
#include <string_view>

#include "geometry/camera.h"

namespace omnipolar {

enum class ConicKind { kEllipse, kHyperbola, kParabola, kLine, kEmpty };
std::string_view ConicKindName(ConicKind kind);

// Default relative tolerance of the classification: quantities below it, relative to the
// conic's own scale, count as zero. Conics computed in double precision carry relative errors of
// ~1e-13; a conic this close to a degenerate or parabolic one cannot be told from it in pixels.
inline constexpr double kConicTolerance = 1e-9;

// Classifies the matrix it is given (symmetrised). The conic is first balanced by a scaling
// (u, v) -> s (u, v) chosen from its own coefficients, so the decision does not depend on the
// pixel scale; then: numerically singular -> "line" (a double line or a real line pair) or
// "empty" (a single real point, imaginary lines); otherwise by the scale-free discriminant
// 2 det(A22) / |A22|^2 in [-1, 1]: ~0 parabola, > 0 ellipse (or "empty" when it has no real
// points), < 0 hyperbola. Throws std::invalid_argument on a non-finite or zero matrix.
ConicKind ClassifyConic(const Eigen::Matrix3d& A, double rtol = kConicTolerance);

// Distance in pixels of each point from the conic: the first-order geometric (Sampson) distance
// |u^T A u| / |grad|, exact for lines; for a double line (rank 1), whose gradient vanishes on the
// curve, the distance to the line itself. NaN for a NaN point.
Eigen::VectorXd ConicDistance(const Eigen::Matrix3d& A, const Eigen::Ref<const RowMatrixX2d>& u);

}  // namespace omnipolar
