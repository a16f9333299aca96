// The essential matrix of two central cameras (Eqs. 25, 26): X2 = R (X1 - t), E = R [t]x and
// x2^T E x1 = 0 for mirror points or bearings x1, x2. t is the centre of camera 2 in frame F1.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>

#include "geometry/camera.h"

namespace omnipolar {

struct Motion {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam2_from_cam1 rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // centre of camera 2 in F1 (mm)
};

Eigen::Matrix3d Skew(const Eigen::Vector3d& v);

// E = R [t]x. Throws std::invalid_argument unless R is a rotation and t is finite and non-zero
// (with t = 0 there is no epipolar geometry).
Eigen::Matrix3d EssentialFromMotion(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

// The paper's linear estimate: total least squares of x2^T E x1 = 0 over >= 8 pairs, on unit
// bearings (rows are normalised first, so mirror points may be passed), then projected onto the
// essential manifold (singular values 1, 1, 0). Returns E with unit Frobenius norm, up to sign.
// Throws std::invalid_argument on < 8 pairs, mismatched counts, non-finite or zero rows.
// Also throws when the pairs fit a whole family of matrices (zero baseline: a pure rotation, or
// another exact degeneracy); subtler degeneracies are for the robust estimator's consensus.
Eigen::Matrix3d EstimateEssential(const Eigen::Ref<const RowMatrixX3d>& x1,
                                  const Eigen::Ref<const RowMatrixX3d>& x2);

// The same estimate for callers that have checked their input (>= 8 finite, non-zero pairs of
// equal count), such as a RANSAC loop: none for a degenerate sample, instead of throwing.
// `weights` (one per pair, optional) scale each pair's equation, e.g. to turn its algebraic
// error into pixels.
std::optional<Eigen::Matrix3d> TryEstimateEssential(const Eigen::Ref<const RowMatrixX3d>& x1,
                                                    const Eigen::Ref<const RowMatrixX3d>& x2,
                                                    const Eigen::VectorXd* weights = nullptr);

// The closest essential matrix (Frobenius) to F, scaled to unit norm.
Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& F);

// The four motions (R, unit t) that E = R [t]x admits up to scale: (R_a, t), (R_a, -t),
// (R_b, t), (R_b, -t). Which one is physical needs a correspondence in front of both cameras.
std::array<Motion, 4> DecomposeEssential(const Eigen::Matrix3d& E);

// The one of the four motions under which most pairs of bearings (x1 in F1, x2 in F2) meet in
// front of both cameras (the majority vote on positive depth); `votes` receives its count.
// Throws std::invalid_argument on mismatched or empty input.
Motion SelectMotion(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX3d>& x1,
                    const Eigen::Ref<const RowMatrixX3d>& x2, int* votes = nullptr);

}  // namespace omnipolar
