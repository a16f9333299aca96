// The minimal relative-pose solver: the (up to 10) essential matrices through 5 pairs of
// bearings, after Nistér (PAMI 2004), on rays anywhere on the sphere (no pinhole, no z > 0).
//
// E lies in the 4-dim null space of the 5 x 9 system x2^T E x1 = 0: E = x X + y Y + z Z + W.
// det E = 0 and 2 E E^T E - trace(E E^T) E = 0 are 10 cubics in (x, y, z); Gauss-Jordan on
// their 10 x 20 coefficients leaves three polynomials linear in x and y, whose 3 x 3 matrix in z
// must be singular: a degree-10 polynomial, whose real roots are isolated by a Sturm sequence
// and polished by Newton. Convention of geometry/essential.h: E = R [t]x, x2^T E x1 = 0.
// Solutions with no W component (measure zero) are not found.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "geometry/camera.h"

namespace omnipolar {

using FivePointRows = Eigen::Matrix<double, 5, 3, Eigen::RowMajor>;

struct FivePointSolutions {
  std::array<Eigen::Matrix3d, 10> E;  // the first `count` hold the real solutions
  int count = 0;
};

// For callers that have checked their input (finite, non-zero rows; any length, they are
// normalised), such as a RANSAC loop: no allocation, no throw. Each E has unit Frobenius norm,
// its sign is arbitrary. A degenerate sample (rank < 5, or a continuum of solutions as for a
// pure rotation) gives fewer solutions or none.
FivePointSolutions SolveFivePoint(const FivePointRows& x1, const FivePointRows& x2);

// The checked version: throws std::invalid_argument unless x1 and x2 are 5 x 3 with finite,
// non-zero rows.
std::vector<Eigen::Matrix3d> FivePointEssentials(const Eigen::Ref<const RowMatrixX3d>& x1,
                                                 const Eigen::Ref<const RowMatrixX3d>& x2);

}  // namespace omnipolar
