// The mirror models of Svoboda & Pajdla (IJCV 2002) and the unified sphere model, as small
// structs of static kernels templated on the scalar so that Ceres Jets pass through.
//
// Frame F: origin at the mirror's effective viewpoint, z along the mirror axis (docs/design.md §2).
// Every model maps between three things:
//   scene point X (any scale)  --MirrorFromScene-->  mirror point m = lambda X
//   mirror point m             --RayFromMirror-->    camera ray r, in F, from the camera centre
//   camera ray v               --MirrorFromRay-->    mirror point m (back-projection)
// For the perspective models r is the direction m - F'; for the orthographic and unified models
// it is the normalised point (x, y, 1). The lens (K, Rc, distortion) maps r to pixels: with
// c = Rc r (the ray in the lens frame) and w = (c_x, c_y) / c_z, the radial-tangential
// distortion (lens_distortion.h) acts on the dimensionless w / LensScale and u = K [w_d; 1].
// LensScale is 1 for the perspective and unified models; for the orthographic (parabolic)
// camera w is in mm and LensScale is b, so its distortion acts on m / b, which is exactly the
// unified (xi = 1) coordinate of the same ray (calib/model_conversion.h): the coefficients carry
// over unchanged between the two models.
// Each kernel returns false where the point is not imaged; it then leaves its output untouched.
//
// The roots below are derived, not copied: the paper prints sqrt(|v|) for |v| in Eqs. 12 and 21
// and b^2 t for b^2 t^2 in Eq. 19. Each root is written in the form that has no cancellation on
// the part of the mirror where it is used (near the axis in particular).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <string_view>

namespace omnipolar {

enum class ModelId { kHyperbolic = 0, kElliptic = 1, kParabolic = 2, kUnified = 3 };

// Hyperbolic mirror (Eq. 11): (z + e)^2 / a^2 - (x^2 + y^2) / b^2 = 1, e = sqrt(a^2 + b^2), the
// sheet around F (z + e > 0); perspective camera with its centre at F' = (0, 0, -2e).
struct HyperbolicModel {
  static constexpr ModelId kId = ModelId::kHyperbolic;
  static constexpr std::string_view kName = "hyperbolic";
  static constexpr int kNumParams = 2;  // a, b (mm)
  static constexpr std::array<std::string_view, kNumParams> kParamNames = {"a_mm", "b_mm"};
  static constexpr double kBearingSign = 1.0;
  static constexpr int kPlaneConicDegree = 2;
  static constexpr bool kPerspective = true;

  template <typename T>
  static T LensScale(const T*) {
    return T(1);
  }

  template <typename T>
  static T Eccentricity(const T* p) {
    using std::sqrt;
    return sqrt(p[0] * p[0] + p[1] * p[1]);
  }

  // m = lambda X with lambda = b^2 / (a|X| - e z) > 0; the denominator vanishes on the
  // asymptotic cone sin(elevation) = a / e, beyond which the ray misses the mirror.
  template <typename T>
  static bool MirrorFromScene(const T* p, const T* X, T* m) {
    using std::sqrt;
    const T a = p[0], b = p[1], e = Eccentricity(p);
    const T r2 = X[0] * X[0] + X[1] * X[1];
    const T norm = sqrt(r2 + X[2] * X[2]);
    // For z > 0 the difference a|X| - e z cancels; (a|X|)^2 - (ez)^2 = a^2 r^2 - b^2 z^2 does not.
    const T denom = X[2] > T(0) ? (a * a * r2 - b * b * X[2] * X[2]) / (a * norm + e * X[2])
                                : a * norm - e * X[2];
    if (!(denom > T(0))) return false;
    const T lambda = b * b / denom;
    for (int i = 0; i < 3; ++i) m[i] = lambda * X[i];
    return true;
  }

  template <typename T>
  static void RayFromMirror(const T* p, const T* m, T* r) {
    r[0] = m[0];
    r[1] = m[1];
    r[2] = m[2] + T(2) * Eccentricity(p);
  }

  // m = F' + mu v; the upper sheet is the far root mu = b^2 / (e v_z - a|v|), written through
  // e^2 v_z^2 - a^2 |v|^2 = b^2 v_z^2 - a^2 rho^2 so that it stays exact near the axis.
  template <typename T>
  static bool MirrorFromRay(const T* p, const T* v, T* m) {
    using std::sqrt;
    const T a = p[0], b = p[1], e = Eccentricity(p);
    const T rho2 = v[0] * v[0] + v[1] * v[1];
    const T norm = sqrt(rho2 + v[2] * v[2]);
    const T inside = b * b * v[2] * v[2] - a * a * rho2;
    if (!(v[2] > T(0)) || !(inside > T(0))) return false;
    const T mu = b * b * (e * v[2] + a * norm) / inside;
    m[0] = mu * v[0];
    m[1] = mu * v[1];
    m[2] = mu * v[2] - T(2) * e;
    return true;
  }

  // The quadric as a 4x4 matrix on [m; 1], scaled by a^2 b^2.
  static Eigen::Matrix4d Quadric(const double* p) {
    const double a = p[0], b = p[1], e = Eccentricity(p);
    Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
    Q(0, 0) = Q(1, 1) = -a * a;
    Q(2, 2) = b * b;
    Q(2, 3) = Q(3, 2) = e * b * b;
    Q(3, 3) = b * b * b * b;  // b^2 (e^2 - a^2)
    return Q;
  }
};

// Elliptic mirror (Eq. 20): (z + e)^2 / a^2 + (x^2 + y^2) / b^2 = 1, e = sqrt(a^2 - b^2), b < a;
// the mirror is the half around F (z + e > 0); perspective camera at F' = (0, 0, -2e).
// The scene ray passes F before it meets the concave mirror, so m = lambda X with lambda < 0
// (the paper's note 2) and the bearing towards the scene is -m / |m|.
struct EllipticModel {
  static constexpr ModelId kId = ModelId::kElliptic;
  static constexpr std::string_view kName = "elliptic";
  static constexpr int kNumParams = 2;  // a, b (mm)
  static constexpr std::array<std::string_view, kNumParams> kParamNames = {"a_mm", "b_mm"};
  static constexpr double kBearingSign = -1.0;
  static constexpr int kPlaneConicDegree = 2;
  static constexpr bool kPerspective = true;

  template <typename T>
  static T LensScale(const T*) {
    return T(1);
  }

  template <typename T>
  static T Eccentricity(const T* p) {
    using std::sqrt;
    return sqrt(p[0] * p[0] - p[1] * p[1]);
  }

  // lambda = -b^2 / (a|X| - e z); the denominator is >= (a - e)|X| > 0, so no cancellation.
  template <typename T>
  static bool MirrorFromScene(const T* p, const T* X, T* m) {
    using std::sqrt;
    const T a = p[0], b = p[1], e = Eccentricity(p);
    const T norm = sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2]);
    const T denom = a * norm - e * X[2];
    if (!(denom > T(0))) return false;
    const T lambda = -b * b / denom;
    for (int i = 0; i < 3; ++i) m[i] = lambda * X[i];
    return m[2] + e > T(0);
  }

  template <typename T>
  static void RayFromMirror(const T* p, const T* m, T* r) {
    r[0] = m[0];
    r[1] = m[1];
    r[2] = m[2] + T(2) * Eccentricity(p);
  }

  // The camera centre F' is inside the ellipsoid, so the positive root is the one imaged:
  // mu = b^2 / (a|v| - e v_z) = b^2 (a|v| + e v_z) / (b^2 v_z^2 + a^2 rho^2).
  template <typename T>
  static bool MirrorFromRay(const T* p, const T* v, T* m) {
    using std::sqrt;
    const T a = p[0], b = p[1], e = Eccentricity(p);
    const T rho2 = v[0] * v[0] + v[1] * v[1];
    const T norm = sqrt(rho2 + v[2] * v[2]);
    const T mu = v[2] > T(0) ? b * b * (a * norm + e * v[2]) / (b * b * v[2] * v[2] + a * a * rho2)
                             : b * b / (a * norm - e * v[2]);
    if (!(mu > T(0))) return false;
    const T mz = mu * v[2] - T(2) * e;
    if (!(mz + e > T(0))) return false;
    m[0] = mu * v[0];
    m[1] = mu * v[1];
    m[2] = mz;
    return true;
  }

  static Eigen::Matrix4d Quadric(const double* p) {
    const double a = p[0], b = p[1], e = Eccentricity(p);
    Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
    Q(0, 0) = Q(1, 1) = a * a;
    Q(2, 2) = b * b;
    Q(2, 3) = Q(3, 2) = e * b * b;
    Q(3, 3) = -b * b * b * b;  // b^2 (e^2 - a^2)
    return Q;
  }
};

// Parabolic mirror (Eq. 7): z = (x^2 + y^2) / (2b) - b/2, focus at F; orthographic camera along
// the axis, [x, y, 1] = Rc^T K^-1 u (Eq. 10).
struct ParabolicModel {
  static constexpr ModelId kId = ModelId::kParabolic;
  static constexpr std::string_view kName = "parabolic";
  static constexpr int kNumParams = 1;  // b (mm)
  static constexpr std::array<std::string_view, kNumParams> kParamNames = {"b_mm"};
  static constexpr double kBearingSign = 1.0;
  static constexpr int kPlaneConicDegree = 1;
  static constexpr bool kPerspective = false;

  // The orthographic lens sees mm: its distortion acts on (x, y) / b.
  template <typename T>
  static T LensScale(const T* p) {
    return p[0];
  }

  // lambda = b / (|X| - z) (Eq. 8); near +z the difference cancels and b (|X| + z) / r^2 is used.
  template <typename T>
  static bool MirrorFromScene(const T* p, const T* X, T* m) {
    using std::sqrt;
    const T b = p[0];
    const T r2 = X[0] * X[0] + X[1] * X[1];
    const T norm = sqrt(r2 + X[2] * X[2]);
    T lambda;
    if (X[2] > T(0)) {
      if (!(r2 > T(0))) return false;  // straight up: reflected to infinity
      lambda = b * (norm + X[2]) / r2;
    } else {
      if (!(norm > T(0))) return false;
      lambda = b / (norm - X[2]);
    }
    for (int i = 0; i < 3; ++i) m[i] = lambda * X[i];
    return true;
  }

  template <typename T>
  static void RayFromMirror(const T*, const T* m, T* r) {
    r[0] = m[0];
    r[1] = m[1];
    r[2] = T(1);
  }

  template <typename T>
  static bool MirrorFromRay(const T* p, const T* v, T* m) {
    const T b = p[0];
    if (!(v[2] != T(0))) return false;
    const T x = v[0] / v[2], y = v[1] / v[2];
    m[0] = x;
    m[1] = y;
    m[2] = (x * x + y * y) / (T(2) * b) - b / T(2);
    return true;
  }

  // The plane n.m = 0 meets the paraboloid in n3 (x^2 + y^2) + 2b (n1 x + n2 y) - b^2 n3 = 0
  // (halved here), a conic in (x, y, 1) that is linear in n.
  static Eigen::Matrix3d PlaneConic(const double* p, const Eigen::Vector3d& n) {
    const double b = p[0];
    Eigen::Matrix3d A;
    A << n.z(), 0.0, b * n.x(),  //
        0.0, n.z(), b * n.y(),   //
        b * n.x(), b * n.y(), -b * b * n.z();
    return A;
  }
};

// The unified sphere model (Geyer-Daniilidis / Mei) in OpenCV's omnidir convention: the unit
// sphere point Xs is projected from (0, 0, -xi). No mirror: its "mirror point" is Xs.
struct UnifiedModel {
  static constexpr ModelId kId = ModelId::kUnified;
  static constexpr std::string_view kName = "unified";
  static constexpr int kNumParams = 1;  // xi
  static constexpr std::array<std::string_view, kNumParams> kParamNames = {"xi"};
  static constexpr double kBearingSign = 1.0;
  static constexpr int kPlaneConicDegree = 2;
  static constexpr bool kPerspective = false;

  template <typename T>
  static T LensScale(const T*) {
    return T(1);
  }

  // The projection is one-to-one on z_s > -min(xi, 1/xi); beyond it points are not imaged.
  template <typename T>
  static bool InDomain(const T* p, const T zs) {
    const T xi = p[0];
    const T limit = xi < T(1) ? xi : T(1) / xi;
    return zs > -limit;
  }

  template <typename T>
  static bool MirrorFromScene(const T* p, const T* X, T* m) {
    using std::sqrt;
    const T norm = sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2]);
    if (!(norm > T(0))) return false;
    for (int i = 0; i < 3; ++i) m[i] = X[i] / norm;
    return InDomain(p, m[2]);
  }

  // z_s + xi cancels towards the back pole; for z_s < 0 it equals
  // (xi^2 (x_s^2 + y_s^2) + (xi^2 - 1) z_s^2) / (xi - z_s) on the unit sphere.
  template <typename T>
  static void RayFromMirror(const T* p, const T* m, T* r) {
    const T xi = p[0];
    r[0] = m[0];
    r[1] = m[1];
    r[2] = m[2] < T(0) ? (xi * xi * (m[0] * m[0] + m[1] * m[1]) + (xi * xi - T(1)) * m[2] * m[2]) /
                             (xi - m[2])
                       : m[2] + xi;
  }

  template <typename T>
  static bool MirrorFromRay(const T* p, const T* v, T* m) {
    using std::sqrt;
    const T xi = p[0];
    if (!(v[2] != T(0))) return false;
    const T x = v[0] / v[2], y = v[1] / v[2];
    const T r2 = x * x + y * y;
    const T disc = T(1) + (T(1) - xi * xi) * r2;
    if (!(disc >= T(0))) return false;
    const T eta = (xi + sqrt(disc)) / (T(1) + r2);
    m[0] = eta * x;
    m[1] = eta * y;
    // eta - xi = (1 - xi^2 r^2) / (sqrt(disc) + xi r^2): the direct difference cancels.
    m[2] = (T(1) - xi * xi * r2) / (sqrt(disc) + xi * r2);
    return InDomain(p, m[2]);
  }

  // Xs = eta xb - xi e3 on the plane n.Xs = 0 and on the sphere gives
  // xi^2 n3^2 |xb|^2 - 2 xi^2 n3 (n.xb) xb3 + (xi^2 - 1) (n.xb)^2 = 0 in xb = (x, y, 1).
  static Eigen::Matrix3d PlaneConic(const double* p, const Eigen::Vector3d& n) {
    const double xi2 = p[0] * p[0];
    const Eigen::Vector3d e3 = Eigen::Vector3d::UnitZ();
    return xi2 * n.z() * n.z() * Eigen::Matrix3d::Identity() -
           xi2 * n.z() * (e3 * n.transpose() + n * e3.transpose()) +
           (xi2 - 1.0) * n * n.transpose();
  }
};

// The perspective mirrors share one derivation (docs/design.md §2): with m = lambda v + F' on the
// plane n.m = 0, [m; 1] ~ M v, M = [-(n.F') I + F' n^T ; n^T], and the conic is M^T Q M.
template <typename Model>
Eigen::Matrix3d PerspectivePlaneConic(const double* p, const Eigen::Vector3d& n) {
  const Eigen::Vector3d F_prime(0.0, 0.0, -2.0 * Model::Eccentricity(p));
  Eigen::Matrix<double, 4, 3> M;
  M.topRows<3>() = F_prime * n.transpose() - n.dot(F_prime) * Eigen::Matrix3d::Identity();
  M.row(3) = n.transpose();
  return M.transpose() * Model::Quadric(p) * M;
}

// Calls f(Model{}) for the model with this id: the one list that the dispatch, the typed tests
// and the bindings read.
template <typename F>
decltype(auto) VisitModel(ModelId id, F&& f) {
  switch (id) {
    case ModelId::kHyperbolic:
      return f(HyperbolicModel{});
    case ModelId::kElliptic:
      return f(EllipticModel{});
    case ModelId::kParabolic:
      return f(ParabolicModel{});
    case ModelId::kUnified:
      break;
  }
  return f(UnifiedModel{});
}

// Every model, in ModelId order, and its name: what the bindings list as the camera models.
inline constexpr std::array<ModelId, 4> kModelIds = {ModelId::kHyperbolic, ModelId::kElliptic,
                                                     ModelId::kParabolic, ModelId::kUnified};
inline std::string_view ModelName(ModelId id) {
  return VisitModel(id, [](auto model) { return decltype(model)::kName; });
}

}  // namespace omnipolar
