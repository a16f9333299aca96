// Circle fits to edge points: the algebraic Kasa fit (a start), a RANSAC over 3-point circles
// (against outlier edges) and the geometric fit, Gauss-Newton on the orthogonal distances
// |x - c| - R with Huber reweighting, whose residuals give the covariance of (cx, cy, R).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "geometry/camera.h"  // RowMatrixX2d

namespace omnipolar {

struct Circle {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius = 0.0;
};

struct CircleFit {
  Circle circle;
  // Covariance of (cx, cy, R) in px^2: sigma^2 (J^T W J)^-1 with sigma^2 estimated from the
  // weighted residuals (N - 3 degrees of freedom).
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double rms_px = 0.0;  // root mean square orthogonal distance of the inliers
  int iterations = 0;
};

// Algebraic fit x^2 + y^2 + D x + E y + F = 0 (Kasa); nullopt for < 3 points or collinear ones.
std::optional<Circle> KasaCircle(const Eigen::Ref<const RowMatrixX2d>& points);

// The circle through three points; nullopt when they are (nearly) collinear.
std::optional<Circle> CircleThrough(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                    const Eigen::Vector2d& c);

// RANSAC: the 3-point circle with the most points within `threshold_px`, radius in
// [min_radius, max_radius]; the mask marks its inliers. Deterministic for a given seed.
std::optional<Circle> RansacCircle(const Eigen::Ref<const RowMatrixX2d>& points,
                                   double threshold_px, double min_radius, double max_radius,
                                   int iterations, unsigned seed, std::vector<char>* inliers);

// Geometric least squares from `start`, Huber weights with scale `huber_px` (<= 0: plain least
// squares). nullopt for < 4 points or when the normal equations are singular.
std::optional<CircleFit> GeometricCircleFit(const Eigen::Ref<const RowMatrixX2d>& points,
                                            const Circle& start, double huber_px,
                                            int max_iterations = 20);

}  // namespace omnipolar
