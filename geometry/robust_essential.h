// Robust E between two catadioptric images: RANSAC with local optimisation over bearings on
// the whole sphere (no hemisphere restriction), scored in pixels.
//
// A sample is 5 random pairs (the minimal solver, geometry/five_point.h: up to 10 hypotheses) or
// 8 (the paper's linear solver, one hypothesis); each pair is scored by the
// larger of two first-order distances, u2 from the epipolar conic of u1 in image 2 and u1 from
// the conic of u2 in image 1, with the truncated quadratic cost of MSAC. A new best model is
// refined by the linear TLSQ on its inliers, each equation weighted to pixels under the current
// model, until its cost stops falling (the local optimisation); the iteration count adapts to the
// inlier ratio for the asked confidence and the sample size. Before the full score, Wald's
// sequential probability ratio test (SPRT, Matas & Chum 2008) visits the pairs in a random order
// and drops a hypothesis as soon as its run of outliers makes it unlikely to beat the best so
// far: a bad hypothesis costs ~10 pairs instead of ~half of them.
// The best model is polished by fits on the pairs within a threshold shrinking from 2x to 1x.
// The motion is then chosen among the four decompositions of E by the vote on positive depth.
// A distorted camera's pixels are scored in its undistorted pixels, where the conics are exact
// (epipolar.h); the distances differ from real pixels by the distortion's local scale (a few %).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "geometry/camera.h"
#include "geometry/essential.h"

namespace omnipolar {

enum class MinimalSolver {
  kFivePoint,   // ~220 samples at 50 % inliers for 0.999 confidence, up to 10 E each
  kEightPoint,  // ~1770 samples at 50 % inliers, one E each
};

struct RansacOptions {
  // 5 points + SPRT: the same recall and accuracy as 8 points (robust_essential_test.cc) in
  // ~5x fewer samples, and ~100x fewer full scores.
  MinimalSolver solver = MinimalSolver::kFivePoint;
  // The SPRT before the full score. Off: every hypothesis is scored over all pairs (with the
  // early exit once it is worse than the best).
  bool sequential_test = true;
  double threshold_px = 2.0;  // inlier if both conic distances are below it
  double confidence = 0.999;  // probability of drawing one all-inlier sample
  int min_iterations = 20;
  int max_iterations = 10000;
  int local_iterations = 5;  // TLSQ refinements of each new best model, at most
  std::uint64_t seed = 0;
  void Check() const;  // throws std::invalid_argument on an impossible option
};

struct RobustEssential {
  Eigen::Matrix3d E;    // unit Frobenius norm
  Motion motion;        // R and unit t, chosen by the positive-depth vote
  int depth_votes = 0;  // inliers in front of both cameras under `motion`
  std::vector<bool> inliers;
  int num_inliers = 0;
  Eigen::VectorXd residuals_px;  // per pair, the larger conic distance (NaN where not imaged)
  int iterations = 0;            // samples drawn
  int hypotheses = 0;            // E the minimal solver returned over all samples
  int models_scored = 0;         // of those, the ones that passed the SPRT (all, without it)
};

// Throws std::invalid_argument on mismatched counts, fewer than 8 pairs or non-finite pixels.
// Returns nothing when no model has 8 inliers (too few inliers, or degenerate data).
std::optional<RobustEssential> EstimateEssentialRansac(const Eigen::Ref<const RowMatrixX2d>& u1,
                                                       const Eigen::Ref<const RowMatrixX2d>& u2,
                                                       const Camera& cam1, const Camera& cam2,
                                                       const RansacOptions& options);

}  // namespace omnipolar
