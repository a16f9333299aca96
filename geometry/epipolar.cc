#include "geometry/epipolar.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "geometry/check.h"

namespace omnipolar {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// |E x1| below this fraction of |E| |x1| means x1 lies on the baseline: u1 is an epipole.
constexpr double kBaselineTolerance = 1e-13;
// A motion passed beside E must give E back to this (both at unit norm, up to sign).
constexpr double kMotionMatchTolerance = 1e-6;

using Conic6 = Eigen::Matrix<double, 6, 1>;

Conic6 Distinct(const Eigen::Matrix3d& A) {
  Conic6 c;
  c << A(0, 0), A(1, 1), A(2, 2), A(0, 1), A(0, 2), A(1, 2);
  return c;
}

// Writes the conic with unit Frobenius norm, row-major; NaN when it vanishes.
inline void StoreNormalised(const double* c, double* out) {
  const double norm2 =
      c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + 2.0 * (c[3] * c[3] + c[4] * c[4] + c[5] * c[5]);
  const double s = norm2 > 0.0 ? 1.0 / std::sqrt(norm2) : kNaN;
  out[0] = s * c[0], out[1] = s * c[3], out[2] = s * c[4];
  out[3] = s * c[3], out[4] = s * c[1], out[5] = s * c[5];
  out[6] = s * c[4], out[7] = s * c[5], out[8] = s * c[2];
}

void StoreNaN(double* out) { std::fill(out, out + 9, kNaN); }

// The loop over pixels with cam1's model known at compile time.
template <typename Model>
void ConicsFor(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX2d>& u1,
               const Camera& cam1, const PlaneConicMap& map, double* out) {
  const Eigen::Matrix3d& H = cam1.RayFromPixelMatrix();
  const double* p = cam1.mirror_params().data();
  const double rim2 = cam1.rim_radius() * cam1.rim_radius();
  const double baseline2 = kBaselineTolerance * kBaselineTolerance * E.squaredNorm();
  const bool distorted = cam1.has_distortion();
  for (Eigen::Index i = 0; i < u1.rows(); ++i, out += 9) {
    Eigen::Vector3d v;
    if (!distorted) {
      v = H.col(0) * u1(i, 0) + H.col(1) * u1(i, 1) + H.col(2);
    } else if (!u1.row(i).allFinite() || !cam1.RayFromPixel<double>(u1.row(i).transpose(), &v)) {
      StoreNaN(out);  // outside the lens's field
      continue;
    }
    Eigen::Vector3d m;
    if (!v.allFinite() || !Model::MirrorFromRay(p, v.data(), m.data()) ||
        m.x() * m.x() + m.y() * m.y() > rim2) {
      StoreNaN(out);
      continue;
    }
    const Eigen::Vector3d n = E * m;
    if (!(n.squaredNorm() > baseline2 * m.squaredNorm())) {
      StoreNaN(out);
      continue;
    }
    StoreNormalised(map.Apply(n).data(), out);
  }
}

Eigen::Vector3d SignedNull(const Eigen::Vector3d& d) {
  Eigen::Index k;
  d.cwiseAbs().maxCoeff(&k);
  return d(k) < 0 ? Eigen::Vector3d(-d) : d;
}

Eigen::Matrix2d ImagesOfDirections(const Camera& cam, const Eigen::Vector3d& d) {
  Eigen::Matrix2d rows;
  for (int k = 0; k < 2; ++k) {
    Eigen::Vector2d u;
    const Eigen::Vector3d direction = k == 0 ? d : Eigen::Vector3d(-d);
    if (cam.Project(direction, &u)) {
      rows.row(k) = u.transpose();
    } else {
      rows.row(k).setConstant(kNaN);
    }
  }
  return rows;
}

// Projects the directions cos(th) a + sin(th) b for th in [th0, th1] into cam.
std::vector<Eigen::Vector2d> SampleGreatCircle(const Camera& cam, const Eigen::Vector3d& a,
                                               const Eigen::Vector3d& b, double th0, double th1,
                                               int samples) {
  std::vector<Eigen::Vector2d> points(samples);
  for (int k = 0; k < samples; ++k) {
    const double th = th0 + (th1 - th0) * k / (samples - 1);
    if (!cam.Project(std::cos(th) * a + std::sin(th) * b, &points[k])) {
      points[k].setConstant(kNaN);
    }
  }
  return points;
}

// Keeps one NaN row between pieces and none at either end.
RowMatrixX2d Polyline(const std::vector<Eigen::Vector2d>& points) {
  std::vector<Eigen::Vector2d> kept;
  for (const auto& p : points) {
    const bool gap = !p.allFinite();
    if (gap && (kept.empty() || !kept.back().allFinite())) continue;
    kept.push_back(p);
  }
  while (!kept.empty() && !kept.back().allFinite()) kept.pop_back();
  RowMatrixX2d out(static_cast<Eigen::Index>(kept.size()), 2);
  for (size_t i = 0; i < kept.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = kept[i];
  return out;
}

void CheckMotionMatches(const Eigen::Matrix3d& E, const Motion& motion) {
  const Eigen::Matrix3d from_motion = EssentialFromMotion(motion.R, motion.t).normalized();
  const Eigen::Matrix3d given = E.normalized();
  const double mismatch = std::min((from_motion - given).norm(), (from_motion + given).norm());
  if (mismatch > kMotionMatchTolerance) {
    ThrowInvalid("the motion (R, t) does not give E: |R [t]x - E| = " + std::to_string(mismatch) +
                 " at unit norm, expected < 1e-6");
  }
}

void CheckEssentialArgument(const Eigen::Matrix3d& E) {
  CheckFinite(E, "E");
  if (!(E.norm() > 0.0)) ThrowInvalid("E must be non-zero, got the zero matrix");
}

}  // namespace

PlaneConicMap::PlaneConicMap(const Camera& camera) {
  G_.setZero();
  const int degree =
      VisitModel(camera.model(), [](auto model) { return decltype(model)::kPlaneConicDegree; });
  const auto at = [&](const Eigen::Vector3d& n) { return Distinct(camera.PlaneConic(n)); };
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  if (degree == 1) {
    for (int i = 0; i < 3; ++i) G_.col(6 + i) = at(I.col(i));
    return;
  }
  Conic6 square[3];
  for (int i = 0; i < 3; ++i) G_.col(i) = square[i] = at(I.col(i));
  // Mixed terms by polarisation: q(e_i + e_j) - q(e_i) - q(e_j) is the n_i n_j coefficient.
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int k = 0; k < 3; ++k) {
    const int i = pairs[k][0], j = pairs[k][1];
    G_.col(3 + k) = at(I.col(i) + I.col(j)) - square[i] - square[j];
  }
}

void EpipolarConics(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX2d>& u1,
                    const Camera& cam1, const Camera& cam2, double* out) {
  CheckEssentialArgument(E);
  const PlaneConicMap map(cam2);
  VisitModel(cam1.model(), [&](auto model) { ConicsFor<decltype(model)>(E, u1, cam1, map, out); });
}

ConicRows EpipolarConics(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX2d>& u1,
                         const Camera& cam1, const Camera& cam2) {
  ConicRows out(u1.rows(), 9);
  EpipolarConics(E, u1, cam1, cam2, out.data());
  return out;
}

Eigen::Matrix3d EpipolarConic(const Eigen::Matrix3d& E, const Eigen::Vector2d& u1,
                              const Camera& cam1, const Camera& cam2) {
  const RowMatrixX2d one = u1.transpose();
  const ConicRows row = EpipolarConics(E, one, cam1, cam2);
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(row.data());
}

Epipoles ComputeEpipoles(const Eigen::Matrix3d& E, const Camera& cam1, const Camera& cam2) {
  CheckEssentialArgument(E);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return Epipoles{ImagesOfDirections(cam1, SignedNull(svd.matrixV().col(2))),
                  ImagesOfDirections(cam2, SignedNull(svd.matrixU().col(2)))};
}

RowMatrixX2d EpipolarArc(const Eigen::Matrix3d& E, const Eigen::Vector2d& u1, const Camera& cam1,
                         const Camera& cam2, const std::optional<Motion>& motion, int samples) {
  CheckEssentialArgument(E);
  if (samples < 2) ThrowInvalid("samples must be >= 2, got " + std::to_string(samples));
  Eigen::Vector3d d1;
  if (!u1.allFinite() || !cam1.Bearing(u1, &d1)) return RowMatrixX2d(0, 2);
  const Eigen::Vector3d n = E * d1;
  if (!(n.norm() > kBaselineTolerance * E.norm())) return RowMatrixX2d(0, 2);

  if (motion) {
    CheckMotionMatches(E, *motion);
    const Eigen::Vector3d a = (-(motion->R * motion->t)).normalized();
    const Eigen::Vector3d w = motion->R * d1;
    const Eigen::Vector3d b = (w - w.dot(a) * a).normalized();
    const double th_max = std::atan2(w.dot(b), w.dot(a));
    return Polyline(SampleGreatCircle(cam2, a, b, 0.0, th_max, samples));
  }
  // The whole great circle of the epipolar plane, started at a gap so no piece is split.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU);
  const Eigen::Vector3d a = svd.matrixU().col(2);
  const Eigen::Vector3d b = n.normalized().cross(a);
  std::vector<Eigen::Vector2d> ring =
      SampleGreatCircle(cam2, a, b, 0.0, 2.0 * std::numbers::pi, samples + 1);
  ring.pop_back();  // the start again
  const auto gap = std::find_if(ring.begin(), ring.end(),
                                [](const Eigen::Vector2d& p) { return !p.allFinite(); });
  if (gap == ring.end()) {
    ring.push_back(ring.front());  // imaged all round: a closed curve
  } else {
    std::rotate(ring.begin(), gap, ring.end());
  }
  return Polyline(ring);
}

}  // namespace omnipolar
