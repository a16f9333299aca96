#include "geometry/robust_essential.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "geometry/check.h"
#include "geometry/epipolar.h"
#include "geometry/five_point.h"

namespace omnipolar {
namespace {

// The linear fit (of the local optimisation, and of the 8-point sample) needs 8 pairs.
constexpr int kMinPairs = 8;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The square of the first-order distance of pixel u from the conic with distinct entries c
// (a11, a22, a33, a12, a13, a23): (u^T A u)^2 / |grad|^2. Squared, because scoring compares
// it with the squared threshold: no square root (nor std::hypot, a fifth of the run time).
double SampsonPx2(const Eigen::Matrix<double, 6, 1>& c, double u, double v) {
  const double au = c(0) * u + c(3) * v + c(4);
  const double av = c(3) * u + c(1) * v + c(5);
  const double f = u * au + v * av + c(4) * u + c(5) * v + c(2);
  return f * f / (4.0 * (au * au + av * av));
}

// SPRT: a good model is rejected with probability <= 1 / kSprtDecision (Wald's bound), which
// the iteration count allows for; a bad one after ~log(kSprtDecision) / 0.6 ~ 12 pairs at 50 %
// inliers. delta, the chance that a pair agrees with a bad model, starts at kSprtDelta0 (the
// weight of kSprtPriorPairs pairs) and follows what the rejected models showed.
constexpr double kSprtDecision = 1000.0;
constexpr double kSprtDelta0 = 0.05;
constexpr double kSprtPriorPairs = 100.0;

int SampleSize(MinimalSolver solver) { return solver == MinimalSolver::kFivePoint ? 5 : 8; }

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
    return std::sqrt(std::max(SampsonPx2(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1)),
                              SampsonPx2(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1))));
  }

  // MSAC cost and inlier count; NaN residuals (an epipole) count as outliers. Stops once the
  // cost passes `bound` (a hypothesis worse than the best so far): it can only grow. A pair
  // whose first distance is past the threshold is an outlier whatever its second one is.
  // `rows`, when given, receives the inliers (complete when the cost stays below `bound`).
  double Cost(const Eigen::Matrix3d& E, int* inliers,
              double bound = std::numeric_limits<double>::infinity(),
              std::vector<Eigen::Index>* rows = nullptr) const {
    double cost = 0.0;
    *inliers = 0;
    if (rows) rows->clear();
    for (Eigen::Index i = 0; i < obs_.x1.rows() && cost < bound; ++i) {
      const Eigen::Vector3d n2 = E * obs_.x1.row(i).transpose();
      const double s2 = SampsonPx2(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1));
      if (!(s2 < threshold2_)) {
        cost += threshold2_;
        continue;
      }
      const Eigen::Vector3d n1 = E.transpose() * obs_.x2.row(i).transpose();
      const double s1 = SampsonPx2(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1));
      const double r2 = std::max(s1, s2);
      if (r2 < threshold2_) {
        cost += r2;
        ++*inliers;
        if (rows) rows->push_back(i);
      } else {
        cost += threshold2_;
      }
    }
    return cost;
  }

  // The MSAC cost over the pairs in `order` under Wald's SPRT: nothing once the likelihood
  // ratio of "E is bad" (a pair agrees with probability delta) over "E is as good as the best"
  // (epsilon) passes kSprtDecision, or once the cost passes `bound`. `tested` and `agreeing`
  // count the pairs visited and the inliers among them.
  std::optional<double> SprtCost(const Eigen::Matrix3d& E, const std::vector<Eigen::Index>& order,
                                 double epsilon, double delta, double bound, int* inliers,
                                 int* tested) const {
    const double agree = delta / epsilon, disagree = (1.0 - delta) / (1.0 - epsilon);
    double ratio = 1.0, cost = 0.0;
    *inliers = 0;
    for (size_t k = 0; k < order.size(); ++k) {
      const Eigen::Index i = order[k];
      const Eigen::Vector3d n2 = E * obs_.x1.row(i).transpose();
      const double s2 = SampsonPx2(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1));
      double r2 = threshold2_;
      if (s2 < threshold2_) {
        const Eigen::Vector3d n1 = E.transpose() * obs_.x2.row(i).transpose();
        const double s1 = SampsonPx2(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1));
        r2 = std::min(threshold2_, std::max(s1, s2));
      }
      cost += r2;
      if (r2 < threshold2_) {
        ++*inliers;
        ratio *= agree;
      } else {
        ratio *= disagree;
      }
      if (ratio > kSprtDecision || cost >= bound) {
        *tested = static_cast<int>(k + 1);
        return std::nullopt;
      }
    }
    *tested = static_cast<int>(order.size());
    return cost;
  }

  // The pairs within `scale` times the threshold under E.
  std::vector<Eigen::Index> Inliers(const Eigen::Matrix3d& E, double scale = 1.0) const {
    const double limit2 = scale * scale * threshold2_;
    std::vector<Eigen::Index> in;
    for (Eigen::Index i = 0; i < obs_.x1.rows(); ++i) {
      const Eigen::Vector3d n2 = E * obs_.x1.row(i).transpose();
      if (!(SampsonPx2(map2_.Apply(n2), obs_.u2(i, 0), obs_.u2(i, 1)) < limit2)) continue;
      const Eigen::Vector3d n1 = E.transpose() * obs_.x2.row(i).transpose();
      if (SampsonPx2(map1_.Apply(n1), obs_.u1(i, 0), obs_.u1(i, 1)) < limit2) in.push_back(i);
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

// Samples needed to draw, with the asked confidence, one all-inlier sample whose model is also
// kept (`kept`: the chance that the SPRT does not reject a good model).
int IterationsNeeded(double inlier_ratio, double confidence, int sample_size, double kept) {
  const double all_inliers = std::pow(inlier_ratio, sample_size) * kept;
  if (all_inliers <= 0.0) return std::numeric_limits<int>::max();
  if (all_inliers >= 1.0) return 0;
  // log1p: a tiny all-inlier chance must not round to log(1) = 0; clamp before the cast (a
  // first model with a few inliers asks for ~1e13 samples, and an overflowed int would end the
  // loop at once).
  const double samples = std::ceil(std::log(1.0 - confidence) / std::log1p(-all_inliers));
  return samples >= static_cast<double>(std::numeric_limits<int>::max())
             ? std::numeric_limits<int>::max()
             : static_cast<int>(samples);
}

}  // namespace

void RansacOptions::Check() const {
  std::ostringstream out;
  if (!(threshold_px > 0.0) || !std::isfinite(threshold_px))
    out << "threshold_px must be finite and > 0, got " << threshold_px;
  else if (!(confidence > 0.0 && confidence < 1.0))
    out << "confidence must be in (0, 1), got " << confidence;
  else if (min_iterations < 1 || max_iterations < min_iterations)
    out << "iterations must satisfy 1 <= min_iterations <= max_iterations, got " << min_iterations
        << " and " << max_iterations;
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
  if (u1.rows() < kMinPairs) {
    ThrowInvalid("robust estimation needs >= 8 point pairs, got " + std::to_string(u1.rows()));
  }
  CheckFinite(u1, "u1");
  CheckFinite(u2, "u2");

  // Pairs with a pixel off the mirror cannot vote; they stay outliers. The conics are exact in
  // undistorted pixels (epipolar.h), so a distorted camera's pixels are scored there.
  Observations obs;
  std::vector<Eigen::Vector3d> b1, b2;
  std::vector<Eigen::Vector2d> p1, p2;
  for (Eigen::Index i = 0; i < u1.rows(); ++i) {
    Eigen::Vector3d d1, d2;
    Eigen::Vector2d q1, q2;
    if (cam1.Bearing(u1.row(i).transpose(), &d1) && cam2.Bearing(u2.row(i).transpose(), &d2) &&
        cam1.UndistortPixel(u1.row(i).transpose(), &q1) &&
        cam2.UndistortPixel(u2.row(i).transpose(), &q2)) {
      b1.push_back(d1), b2.push_back(d2), p1.push_back(q1), p2.push_back(q2);
      obs.index.push_back(i);
    }
  }
  const Eigen::Index n = static_cast<Eigen::Index>(obs.index.size());
  if (n < kMinPairs) return std::nullopt;
  obs.x1.resize(n, 3), obs.x2.resize(n, 3), obs.u1.resize(n, 2), obs.u2.resize(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    obs.x1.row(k) = b1[k], obs.x2.row(k) = b2[k];
    obs.u1.row(k) = p1[k], obs.u2.row(k) = p2[k];
  }

  const Scorer scorer(obs, cam1, cam2, options.threshold_px);
  std::mt19937_64 rng(options.seed);
  std::vector<Eigen::Index> all(n);
  for (Eigen::Index k = 0; k < n; ++k) all[k] = k;

  const int sample_size = SampleSize(options.solver);
  const double kept = options.sequential_test ? 1.0 - 1.0 / kSprtDecision : 1.0;
  // The SPRT needs the pairs in an order unrelated to the caller's (who may list inliers first).
  std::vector<Eigen::Index> order;
  if (options.sequential_test) {
    order = all;
    std::shuffle(order.begin(), order.end(), rng);
  }
  double rejected_tested = 0.0, rejected_agreeing = 0.0;

  std::optional<Eigen::Matrix3d> best;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_inliers = 0;
  int needed = options.max_iterations;
  int iteration = 0, hypotheses = 0, models_scored = 0;
  FivePointRows s1, s2;
  for (; iteration < std::max(options.min_iterations, std::min(needed, options.max_iterations));
       ++iteration) {
    // A partial Fisher-Yates shuffle draws distinct pairs.
    for (int k = 0; k < sample_size; ++k) {
      std::uniform_int_distribution<Eigen::Index> pick(k, n - 1);
      std::swap(all[k], all[pick(rng)]);
    }
    FivePointSolutions models;
    if (options.solver == MinimalSolver::kFivePoint) {
      for (int k = 0; k < 5; ++k) s1.row(k) = obs.x1.row(all[k]), s2.row(k) = obs.x2.row(all[k]);
      models = SolveFivePoint(s1, s2);
    } else {
      const std::vector<Eigen::Index> sample(all.begin(), all.begin() + kMinPairs);
      const std::optional<Eigen::Matrix3d> E = Fit(obs, sample);
      if (E) models.E[models.count++] = *E;
    }
    hypotheses += models.count;
    for (int h = 0; h < models.count; ++h) {
      std::optional<Eigen::Matrix3d> E = models.E[h];
      int inliers = 0;
      double cost;
      if (options.sequential_test && best) {
        // epsilon: the best model's inlier ratio; delta below it, or the test inverts.
        const double epsilon = std::max(static_cast<double>(best_inliers) / n, 1e-3);
        const double delta = std::clamp((rejected_agreeing + kSprtDelta0 * kSprtPriorPairs) /
                                            (rejected_tested + kSprtPriorPairs),
                                        1e-4, 0.5 * epsilon);
        int tested = 0;
        const std::optional<double> sprt_cost =
            scorer.SprtCost(*E, order, epsilon, delta, best_cost, &inliers, &tested);
        if (!sprt_cost) {
          rejected_tested += tested, rejected_agreeing += inliers;
          continue;
        }
        cost = *sprt_cost;
      } else {
        cost = scorer.Cost(*E, &inliers, best_cost);
      }
      ++models_scored;
      if (cost >= best_cost) continue;
      // Local optimisation: TLSQ on the inliers while it lowers the cost.
      // The first fit takes the pairs within twice the threshold: a model from a noisy minimal
      // sample holds only part of the inliers within the threshold itself.
      std::vector<Eigen::Index> in = scorer.Inliers(*E, 2.0), refined_in;
      for (int lo = 0; lo < options.local_iterations; ++lo) {
        if (static_cast<int>(in.size()) < kMinPairs) break;
        const std::optional<Eigen::Matrix3d> refined = Fit(obs, in, &scorer, &*E);
        if (!refined) break;
        int refined_inliers = 0;
        const double refined_cost = scorer.Cost(*refined, &refined_inliers, cost, &refined_in);
        if (refined_cost >= cost) break;
        E = refined, cost = refined_cost, inliers = refined_inliers;
        in.swap(refined_in);
      }
      best = E, best_cost = cost, best_inliers = inliers;
      needed =
          IterationsNeeded(static_cast<double>(inliers) / n, options.confidence, sample_size, kept);
    }
  }
  if (!best || best_inliers < kMinPairs) return std::nullopt;

  // Final polish of the best model: a model from a noisy minimal sample can sit a pixel off
  // the inliers near the image's edges, and the pixel weights it gives the fit can hold the
  // weighted fit at a wrong fixed point. So the first fit is unweighted (it does not depend on
  // the model), on the pairs within 3x the threshold; weighted fits follow over a threshold
  // shrinking to 1x, each kept if it lowers the cost.
  bool weighted = false;
  for (double scale : {3.0, 2.0, 1.5, 1.25, 1.0, 1.0, 1.0, 1.0}) {
    const std::vector<Eigen::Index> in = scorer.Inliers(*best, scale);
    if (static_cast<int>(in.size()) < kMinPairs) break;
    const std::optional<Eigen::Matrix3d> refined =
        weighted ? Fit(obs, in, &scorer, &*best) : Fit(obs, in);
    weighted = true;
    if (!refined) continue;
    int refined_inliers = 0;
    const double refined_cost = scorer.Cost(*refined, &refined_inliers, best_cost);
    if (refined_cost < best_cost) best = refined, best_cost = refined_cost;
  }

  RobustEssential result;
  result.E = best->normalized();
  result.iterations = iteration;
  result.hypotheses = hypotheses;
  result.models_scored = models_scored;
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
