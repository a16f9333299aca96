#include "geometry/robust_essential.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "geometry/check.h"
#include "geometry/epipolar.h"

namespace omnipolar {
namespace {

constexpr int kSampleSize = 8;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The first-order distance of pixel u from the conic with distinct entries c
// (a11, a22, a33, a12, a13, a23): |u^T A u| / |grad|.
double SampsonPx(const Eigen::Matrix<double, 6, 1>& c, double u, double v) {
  const double au = c(0) * u + c(3) * v + c(4);
  const double av = c(3) * u + c(1) * v + c(5);
  const double f = u * au + v * av + c(4) * u + c(5) * v + c(2);
  return std::abs(f) / (2.0 * std::hypot(au, av));
}

// The pairs both cameras image, as bearings and pixels.
struct Observations {
  RowMatrixX3d x1, x2;
  RowMatrixX2d u1, u2;
  std::vector<Eigen::Index> index;  // row in the caller's arrays
};

class Scorer {
 public:
  Scorer(const Observations& obs, const Camera& cam1, const Camera& cam2, double threshold_px)
      : obs_(obs), map1_(cam1), map2_(cam2), threshold2_(threshold_px * threshold_px) {}

  // The larger of the two conic distances of pair i under E.
  double Residual(const Eigen::Matrix3d& E, Eigen::Index i) const {
    const Eigen::Vector3d n2 = E * obs_.x1.row(i).transpose();
    const Eigen::Vector3d n1 = E.transpose() * obs_.x2.row(i).transpose();
    return std::max(SampsonPx(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1)),
                    SampsonPx(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1)));
  }

  // MSAC cost and inlier count; NaN residuals (an epipole) count as outliers. Stops once the
  // cost passes `bound` (a hypothesis worse than the best so far): it can only grow. A pair
  // whose first distance is past the threshold is an outlier whatever its second one is.
  double Cost(const Eigen::Matrix3d& E, int* inliers,
              double bound = std::numeric_limits<double>::infinity()) const {
    double cost = 0.0;
    *inliers = 0;
    for (Eigen::Index i = 0; i < obs_.x1.rows() && cost < bound; ++i) {
      const Eigen::Vector3d n2 = E * obs_.x1.row(i).transpose();
      const double d2 = SampsonPx(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1));
      if (!(d2 * d2 < threshold2_)) {
        cost += threshold2_;
        continue;
      }
      const Eigen::Vector3d n1 = E.transpose() * obs_.x2.row(i).transpose();
      const double d1 = SampsonPx(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1));
      const double r2 = std::max(d1 * d1, d2 * d2);
      if (r2 < threshold2_) {
        cost += r2;
        ++*inliers;
      } else {
        cost += threshold2_;
      }
    }
    return cost;
  }

  std::vector<Eigen::Index> Inliers(const Eigen::Matrix3d& E) const {
    std::vector<Eigen::Index> in;
    for (Eigen::Index i = 0; i < obs_.x1.rows(); ++i) {
      const double r = Residual(E, i);
      if (r * r < threshold2_) in.push_back(i);
    }
    return in;
  }

 private:
  const Observations& obs_;
  PlaneConicMap map1_, map2_;
  double threshold2_;
};

// The linear estimate from the given pairs. With a current model, each pair's equation is
// weighted by its pixels per unit of algebraic error under it (r_i / |x2^T E x1|), so that the
// fit minimises pixel distances to first order rather than angles: the sphere model's pixel
// density, for one, varies tenfold across its image.
std::optional<Eigen::Matrix3d> Fit(const Observations& obs, const std::vector<Eigen::Index>& rows,
                                   const Scorer* scorer = nullptr,
                                   const Eigen::Matrix3d* current = nullptr) {
  RowMatrixX3d a(rows.size(), 3), b(rows.size(), 3);
  for (size_t k = 0; k < rows.size(); ++k) {
    a.row(k) = obs.x1.row(rows[k]);
    b.row(k) = obs.x2.row(rows[k]);
  }
  if (!scorer || !current) return TryEstimateEssential(a, b);
  Eigen::VectorXd weights(rows.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    const double algebraic = std::abs(b.row(k).dot(*current * a.row(k).transpose()));
    const double pixels = scorer->Residual(*current, rows[k]);
    weights(k) = algebraic > 1e-12 && std::isfinite(pixels) ? pixels / algebraic : -1.0;
  }
  // Pairs the model fits exactly carry no scale of their own: give them the median weight.
  std::vector<double> valid;
  for (double w : weights) {
    if (w > 0.0) valid.push_back(w);
  }
  if (valid.empty()) return TryEstimateEssential(a, b);
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  const double median = valid[valid.size() / 2];
  for (double& w : weights) {
    if (!(w > 0.0)) w = median;
  }
  return TryEstimateEssential(a, b, &weights);
}

int IterationsNeeded(double inlier_ratio, double confidence) {
  const double all_inliers = std::pow(inlier_ratio, kSampleSize);
  if (all_inliers <= 0.0) return std::numeric_limits<int>::max();
  if (all_inliers >= 1.0) return 0;
  return static_cast<int>(std::ceil(std::log(1.0 - confidence) / std::log(1.0 - all_inliers)));
}

}  // namespace

void RansacOptions::Check() const {
  std::ostringstream out;
  if (!(threshold_px > 0.0) || !std::isfinite(threshold_px))
    out << "threshold_px must be finite and > 0, got " << threshold_px;
  else if (!(confidence > 0.0 && confidence < 1.0))
    out << "confidence must be in (0, 1), got " << confidence;
  else if (min_iterations < 1 || max_iterations < min_iterations)
    out << "iterations must satisfy 1 <= min_iterations <= max_iterations, got "
        << min_iterations << " and " << max_iterations;
  else if (local_iterations < 0)
    out << "local_iterations must be >= 0, got " << local_iterations;
  if (!out.str().empty()) ThrowInvalid(out.str());
}

std::optional<RobustEssential> EstimateEssentialRansac(const Eigen::Ref<const RowMatrixX2d>& u1,
                                                       const Eigen::Ref<const RowMatrixX2d>& u2,
                                                       const Camera& cam1, const Camera& cam2,
                                                       const RansacOptions& options) {
  options.Check();
  if (u1.rows() != u2.rows()) {
    std::ostringstream out;
    out << "u1 and u2 must have the same number of points, got " << u1.rows() << " and "
        << u2.rows();
    ThrowInvalid(out.str());
  }
  if (u1.rows() < kSampleSize) {
    ThrowInvalid("robust estimation needs >= 8 point pairs, got " + std::to_string(u1.rows()));
  }
  CheckFinite(u1, "u1");
  CheckFinite(u2, "u2");

  // Pairs with a pixel off the mirror cannot vote; they stay outliers.
  Observations obs;
  std::vector<Eigen::Vector3d> b1, b2;
  for (Eigen::Index i = 0; i < u1.rows(); ++i) {
    Eigen::Vector3d d1, d2;
    if (cam1.Bearing(u1.row(i).transpose(), &d1) && cam2.Bearing(u2.row(i).transpose(), &d2)) {
      b1.push_back(d1), b2.push_back(d2), obs.index.push_back(i);
    }
  }
  const Eigen::Index n = static_cast<Eigen::Index>(obs.index.size());
  if (n < kSampleSize) return std::nullopt;
  obs.x1.resize(n, 3), obs.x2.resize(n, 3), obs.u1.resize(n, 2), obs.u2.resize(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    obs.x1.row(k) = b1[k], obs.x2.row(k) = b2[k];
    obs.u1.row(k) = u1.row(obs.index[k]), obs.u2.row(k) = u2.row(obs.index[k]);
  }

  const Scorer scorer(obs, cam1, cam2, options.threshold_px);
  std::mt19937_64 rng(options.seed);
  std::vector<Eigen::Index> all(n);
  for (Eigen::Index k = 0; k < n; ++k) all[k] = k;

  std::optional<Eigen::Matrix3d> best;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_inliers = 0;
  int needed = options.max_iterations;
  int iteration = 0;
  for (; iteration < std::max(options.min_iterations, std::min(needed, options.max_iterations));
       ++iteration) {
    // A partial Fisher-Yates shuffle draws 8 distinct pairs.
    for (int k = 0; k < kSampleSize; ++k) {
      std::uniform_int_distribution<Eigen::Index> pick(k, n - 1);
      std::swap(all[k], all[pick(rng)]);
    }
    const std::vector<Eigen::Index> sample(all.begin(), all.begin() + kSampleSize);
    std::optional<Eigen::Matrix3d> E = Fit(obs, sample);
    if (!E) continue;
    int inliers = 0;
    double cost = scorer.Cost(*E, &inliers, best_cost);
    if (cost >= best_cost) continue;
    // Local optimisation: TLSQ on the inliers while it lowers the cost.
    for (int lo = 0; lo < options.local_iterations; ++lo) {
      const std::vector<Eigen::Index> in = scorer.Inliers(*E);
      if (static_cast<int>(in.size()) < kSampleSize) break;
      const std::optional<Eigen::Matrix3d> refined = Fit(obs, in, &scorer, &*E);
      if (!refined) break;
      int refined_inliers = 0;
      const double refined_cost = scorer.Cost(*refined, &refined_inliers);
      if (refined_cost >= cost) break;
      E = refined, cost = refined_cost, inliers = refined_inliers;
    }
    best = E, best_cost = cost, best_inliers = inliers;
    needed = IterationsNeeded(static_cast<double>(inliers) / n, options.confidence);
  }
  if (!best || best_inliers < kSampleSize) return std::nullopt;

  RobustEssential result;
  result.E = best->normalized();
  result.iterations = iteration;
  result.inliers.assign(u1.rows(), false);
  result.residuals_px = Eigen::VectorXd::Constant(u1.rows(), kNaN);
  const std::vector<Eigen::Index> in = scorer.Inliers(result.E);
  RowMatrixX3d in1(in.size(), 3), in2(in.size(), 3);
  for (size_t k = 0; k < in.size(); ++k) {
    result.inliers[obs.index[in[k]]] = true;
    in1.row(k) = obs.x1.row(in[k]), in2.row(k) = obs.x2.row(in[k]);
  }
  for (Eigen::Index k = 0; k < n; ++k) {
    result.residuals_px(obs.index[k]) = scorer.Residual(result.E, k);
  }
  result.num_inliers = static_cast<int>(in.size());
  result.motion = SelectMotion(result.E, in1, in2, &result.depth_votes);
  return result;
}

}  // namespace omnipolar
