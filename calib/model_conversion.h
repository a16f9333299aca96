// Exact conversion between a physical mirror camera with an aligned lens and the unified sphere
// model (UnifiedCamera, OpenCV omnidir), after Geyer & Daniilidis (2000) and Barreto & Araujo
// (2001): every central catadioptric camera is a sphere projection from (0, 0, -xi) followed by
// a linear map of the image.
//
// Derived for this code's conventions (mirror_models.h), with d = X/|X| the scene direction in F:
//   hyperbolic  x = b^2 d_x / (2ea + (2a^2 + b^2) d'_z)  ->  xi = 2ea / (2a^2 + b^2),
//               s = b^2 / (2a^2 + b^2),   d' = (d_x, d_y, -d_z)
//   elliptic    x = -b^2 d_x / (2ea + (2a^2 - b^2) d'_z) ->  xi = 2ea / (2a^2 - b^2),
//               s = b^2 / (2a^2 - b^2),   d' = -d  (the rays cross at F before the mirror)
//   parabolic   x = b d_x / (1 + d'_z)                   ->  xi = 1, s = b,  d' = (d_x, d_y, -d_z)
// with x, y the mirror camera's normalised coordinates; the unified camera sees d' with
// K_unified = K diag(s, s, 1). Here xi = d / sqrt(d^2 + 4p^2) of Geyer-Daniilidis with
// d = 2e the focal distance and 4p = 2b^2/a the latus rectum. Inverses, with q = sqrt(1 - xi^2):
// hyperbolic b^2/a^2 = 2q / (1 - q), elliptic b^2/a^2 = 2q / (1 + q), and for both s = q.
// So a hyperbolic and an elliptic mirror of the same xi, with the same lens, give the same image
// up to a half-turn of the scene about the axis (-I = diag(1, 1, -1) diag(-1, -1, 1)): images
// alone cannot tell the two apart, and their calibrations agree in K, Rc and the fit.
//
// The frame change d' = D d is a reflection (det D = -1): a mirror reverses handedness, and a
// unified camera with positive focal lengths is an unreflected projection. For planar boards
// this does not show (a board pose R maps to D R diag(1, 1, -1), again a rotation).
//
// Lens distortion carries over exactly: the mirror lens's normalised coordinates (camera.h: w /
// LensScale) are sigma times the unified ones, sigma = s for the perspective mirrors and 1 for
// the parabolic one (its LensScale is b = s), so radial-tangential coefficients (k1, k2, p1, p2)
// of the mirror lens are (k1 sigma^2, k2 sigma^4, p1 sigma, p2 sigma) of the unified camera.
//
// Only the mirror's shape is observable from images: a (or b, parabolic) sets the scale and is
// chosen by the caller (`scale_mm`).
#pragma once

#include <Eigen/Core>

#include "geometry/camera.h"

namespace omnipolar {

struct UnifiedEquivalent {
  UnifiedCamera camera;
  // X_unified = unified_from_mirror X_F: D (above) times Rc, a rotation about z which the
  // symmetric mirror lets the frame absorb.
  Eigen::Matrix3d unified_from_mirror;
};

struct MirrorEquivalent {
  Camera camera;  // HyperbolicCamera, EllipticCamera or ParabolicCamera with Rc = I, no rim
  Eigen::Matrix3d mirror_from_unified;  // X_F = mirror_from_unified X_unified
};

// Throws std::invalid_argument when `mirror` is a UnifiedCamera or its Rc is not a rotation
// about the axis (a tilted lens has no exact unified equivalent).
UnifiedEquivalent UnifiedFromMirror(const Camera& mirror);

// The mirror camera of kind `model` (not kUnified) equivalent to `unified`; `scale_mm` is a for
// the hyperbolic and elliptic mirrors, b for the parabolic one. Throws std::invalid_argument
// unless 0 < xi < 1 (hyperbolic, elliptic) or |xi - 1| <= 1e-12 (parabolic).
MirrorEquivalent MirrorFromUnified(const UnifiedCamera& unified, ModelId model, double scale_mm);

// The xi and image scale s of a mirror (parameters in the model's order), as above.
struct UnifiedShape {
  double xi;
  double s;
};
UnifiedShape UnifiedShapeOf(ModelId model, const double* mirror_params);

// The frame change D for a model: diag(1, 1, -1), or -I for the elliptic mirror.
Eigen::Matrix3d ReflectionToUnified(ModelId model);

}  // namespace omnipolar
