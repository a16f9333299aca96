#include "calib/rig_model_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

namespace omnipolar {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
// Exact motions: the fit is a Newton solve of a consistent system, so the truth comes back to
// the solver's tolerance (1e-12 relative); 1e-7 leaves room for the conditioning (~1e3).
constexpr double kExactMm = 1e-7, kExactRad = 1e-9;
// Noisy motions: each estimate within 5 of its standard deviations (a 6e-7 chance per
// parameter of failing when the covariance is right).
constexpr double kSigmas = 5.0;
// Per-axis noise of the pipeline's motions on the sim at 1024 px, as the fit of a 5 x 7 sweep
// found them (RMS residuals 0.003 deg of rotation, 0.12 deg of direction), rounded up.
constexpr double kRotationNoiseRad = 0.005 * kDeg, kTranslationNoiseRad = 0.1 * kDeg;

Eigen::Matrix3d Rot(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

// The true bench: turntable axis z through p, the rest as the test sets it.
struct TrueRig {
  Eigen::Vector3d point_mm{10.0, -5.0, 0.0};
  Eigen::Vector3d viewpoint_mm{83.0, -5.0, 25.0};  // 73 mm from the axis, 25 mm above p
  Eigen::Matrix3d camera_rotation = Rot({1, 0, 0}, 2.0 * kDeg);  // the camera rolled 2 deg
  Eigen::Vector3d rail = Eigen::Vector3d(1.0, 0.0, std::tan(1.0 * kDeg)).normalized();

  std::pair<Eigen::Matrix3d, Eigen::Vector3d> Pose(double s, double theta) const {
    const Eigen::Matrix3d Z = Rot({0, 0, 1}, theta);
    return {Z * camera_rotation, s * rail + point_mm + Z * (viewpoint_mm - point_mm)};
  }
  RigMotionPair Pair(double sa, double ta, double sb, double tb) const {
    const auto [Ra, Fa] = Pose(sa, ta);
    const auto [Rb, Fb] = Pose(sb, tb);
    RigMotionPair p;
    p.rail_a_mm = sa, p.turntable_a_rad = ta, p.rail_b_mm = sb, p.turntable_b_rad = tb;
    p.R = Rb.transpose() * Ra;
    p.t = (Ra.transpose() * (Fb - Fa)).normalized();
    p.rotation_covariance = Eigen::Matrix3d::Identity() * kRotationNoiseRad * kRotationNoiseRad;
    p.sigma_translation_rad = std::sqrt(2.0) * kTranslationNoiseRad;
    return p;
  }
};

RigGauge GaugeOf(const TrueRig& rig) {
  RigGauge gauge;
  gauge.turntable_point_mm = rig.point_mm;
  gauge.viewpoint_direction = rig.viewpoint_mm - rig.point_mm;
  gauge.viewpoint_height_mm = (rig.viewpoint_mm - rig.point_mm).z();
  return gauge;
}

// The 5 x 7 grid (rail 0..200 mm, turntable 0..90 deg) and its pairs one step apart, along
// either axis or both (what `omnipolar batch --pairs neighbours` runs).
std::vector<RigMotionPair> GridPairs(const TrueRig& rig, bool move_rail = true,
                                     bool move_turntable = true, bool with_turns_alone = true) {
  const int rails = move_rail ? 5 : 1, turns = move_turntable ? 7 : 1;
  std::vector<RigMotionPair> pairs;
  for (int i = 0; i < rails; ++i) {
    for (int j = 0; j < turns; ++j) {
      for (const auto& [di, dj] : {std::pair{1, 0}, {0, 1}, {1, 1}, {1, -1}}) {
        if (i + di >= rails || j + dj < 0 || j + dj >= turns) continue;
        if (di == 0 && !with_turns_alone) continue;
        pairs.push_back(
            rig.Pair(50.0 * i, 15.0 * j * kDeg, 50.0 * (i + di), 15.0 * (j + dj) * kDeg));
      }
    }
  }
  return pairs;
}

void AddNoise(std::vector<RigMotionPair>* pairs, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  for (RigMotionPair& p : *pairs) {
    const Eigen::Vector3d omega(normal(*rng), normal(*rng), normal(*rng));
    p.R = Rot(omega, kRotationNoiseRad * omega.norm()) * p.R;
    const Eigen::Vector3d step = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
    p.t = (p.t + kTranslationNoiseRad * (step - step.dot(p.t) * p.t)).normalized();
  }
}

// The rotation taking the fitted camera rotation to the true one, as a rotation vector in the
// gauge frame (the covariance's coordinates).
Eigen::Vector3d RotationError(const RigModelFit& fit, const TrueRig& truth) {
  const Eigen::AngleAxisd error(truth.camera_rotation * fit.camera_rotation.transpose());
  return error.angle() * error.axis();  // the gauge frame is the base frame here (x radial)
}

TEST(RigModelFit, ExactMotionsGiveBackTheRig) {
  const TrueRig truth;
  const RigModelFit fit = FitRigModel(GridPairs(truth), GaugeOf(truth));
  ASSERT_TRUE(fit.determined) << fit.message;
  EXPECT_NEAR(fit.viewpoint_offset_mm, 73.0, kExactMm);
  EXPECT_LT((fit.viewpoint_mm - truth.viewpoint_mm).norm(), kExactMm);
  EXPECT_LT(RotationError(fit, truth).norm(), kExactRad);
  EXPECT_LT((fit.rail_direction - truth.rail).norm(), kExactRad);
  EXPECT_LT(fit.rms_rotation_residual_deg, 1e-7);
  EXPECT_EQ(fit.num_pairs, 4 * 7 + 5 * 6 + 2 * 4 * 6);  // 28 rail, 30 turntable, 48 both
}

TEST(RigModelFit, NoisyMotionsFallWithinTheCovariance) {
  const TrueRig truth;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937_64 rng(seed);
    std::vector<RigMotionPair> pairs = GridPairs(truth);
    AddNoise(&pairs, &rng);
    const RigModelFit fit = FitRigModel(pairs, GaugeOf(truth));
    ASSERT_TRUE(fit.determined) << fit.message;
    EXPECT_LT(std::abs(fit.viewpoint_offset_mm - 73.0), kSigmas * fit.sigma[0]);
    const Eigen::Vector3d rotation = RotationError(fit, truth);
    for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(rotation[k]), kSigmas * fit.sigma[1 + k]);
    // The rail's error in its own tangent coordinates (azimuth about z, then tilt).
    const Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(fit.rail_direction).normalized();
    const Eigen::Vector3d v = fit.rail_direction.cross(u);
    EXPECT_LT(std::abs(truth.rail.dot(u)), kSigmas * fit.sigma[4]);
    EXPECT_LT(std::abs(truth.rail.dot(v)), kSigmas * fit.sigma[5]);
    // The noise was what the pairs said it was: the variance factor is ~1 (the median of 106
    // chi-square(5) values, over its expectation: 1 +- 0.09 at one sigma).
    EXPECT_NEAR(fit.variance_factor, 1.0, 0.45);
    // And the fit is useful: the offset and the tilts to a third of the sim check's 0.5 mm
    // and 0.05 deg. The camera's turn about the axis and the rail's azimuth rest on the part
    // of each translation the turntable causes (19 mm for 15 deg, against 50 mm of rail), so
    // one-step pairs leave them several times looser.
    EXPECT_LT(fit.sigma[0], 0.5 / 3.0);
    for (int k : {1, 2, 5}) EXPECT_LT(fit.sigma[k], 0.05 * kDeg / 3.0) << k;
    for (int k : {3, 4}) EXPECT_LT(fit.sigma[k], 0.05 * kDeg) << k;
  }
}

TEST(RigModelFit, AViewpointElsewhereAboutTheAxisGivesTheSameMotions) {
  // The gauge says the viewpoint lies along +x; the true one lies 40 deg round the axis. No
  // motion can tell the two apart: the fit is the true rig turned about the axis.
  TrueRig truth;
  const RigGauge gauge = GaugeOf(truth);  // viewpoint along +x of p
  const Eigen::Matrix3d turn = Rot({0, 0, 1}, 40.0 * kDeg);
  truth.viewpoint_mm = truth.point_mm + turn * (truth.viewpoint_mm - truth.point_mm);
  truth.camera_rotation = turn * truth.camera_rotation;
  truth.rail = turn * truth.rail;
  const std::vector<RigMotionPair> pairs = GridPairs(truth);
  const RigModelFit fit = FitRigModel(pairs, gauge);
  ASSERT_TRUE(fit.determined) << fit.message;
  EXPECT_NEAR(fit.viewpoint_offset_mm, 73.0, kExactMm);
  EXPECT_NEAR((fit.viewpoint_mm - truth.point_mm).normalized().dot(Eigen::Vector3d::UnitX()),
              std::cos(std::atan2(25.0, 73.0)), 1e-9);
  const Eigen::Matrix3d back = turn.transpose();
  EXPECT_LT((fit.camera_rotation - back * truth.camera_rotation).norm(), kExactRad);
  EXPECT_LT((fit.rail_direction - back * truth.rail).norm(), kExactRad);
}

TEST(RigModelFit, AFewWildPairsAreDownWeighted) {
  const TrueRig truth;
  std::mt19937_64 rng(7);
  std::vector<RigMotionPair> pairs = GridPairs(truth);
  AddNoise(&pairs, &rng);
  const RigModelFit clean = FitRigModel(pairs, GaugeOf(truth));
  for (int k : {3, 40, 77}) {  // a wrong match set: 2 degrees of rotation, 10 of direction
    pairs[k].R = Rot({0.3, 1.0, 0.2}, 2.0 * kDeg) * pairs[k].R;
    pairs[k].t = (Rot({1.0, 0.0, 0.4}, 10.0 * kDeg) * pairs[k].t).normalized();
  }
  const RigModelFit fit = FitRigModel(pairs, GaugeOf(truth));
  ASSERT_TRUE(fit.determined && clean.determined);
  // Three outliers of ~200 sigmas move the Huber fit by a few of its sigmas at most.
  EXPECT_LT(std::abs(fit.viewpoint_offset_mm - 73.0), 3.0 * kSigmas * clean.sigma[0]);
  EXPECT_LT(RotationError(fit, truth).norm(), 3.0 * kSigmas * clean.sigma.segment<3>(1).norm());
}

std::vector<std::string> Sorted(std::vector<std::string> names) {
  std::sort(names.begin(), names.end());
  return names;
}

TEST(RigModelFit, ATurntableOnlySweepNamesTheScaleAndTheRail) {
  const RigModelFit fit = FitRigModel(GridPairs(TrueRig(), false, true), GaugeOf(TrueRig()));
  EXPECT_FALSE(fit.determined);
  EXPECT_EQ(Sorted(fit.undetermined), Sorted({"viewpoint_offset_mm", "rail_azimuth", "rail_tilt"}));
  EXPECT_NE(fit.message.find("rail never moved"), std::string::npos) << fit.message;
}

TEST(RigModelFit, ARailOnlySweepNamesEverything) {
  const RigModelFit fit = FitRigModel(GridPairs(TrueRig(), true, false), GaugeOf(TrueRig()));
  EXPECT_FALSE(fit.determined);
  EXPECT_EQ(fit.undetermined.size(), 6u);
  EXPECT_NE(fit.message.find("turntable never turned"), std::string::npos) << fit.message;
}

TEST(RigModelFit, TwoPosesAreTooFew) {
  const TrueRig truth;
  const RigModelFit fit = FitRigModel({truth.Pair(0, 0, 100, 15 * kDeg)}, GaugeOf(truth));
  EXPECT_FALSE(fit.determined);
  EXPECT_EQ(fit.undetermined.size(), 6u);
  EXPECT_NE(fit.message.find("too few poses: 2"), std::string::npos) << fit.message;
}

TEST(RigModelFit, AViewpointOnTheAxisLeavesItsTurnUndetermined) {
  // With F0 on the axis, nothing ties the camera's turn about the axis to the base frame but
  // the rail, so the camera's axial rotation and the rail's azimuth trade against each other.
  TrueRig truth;
  truth.viewpoint_mm = truth.point_mm + Eigen::Vector3d(0.0, 0.0, 25.0);
  RigGauge gauge = GaugeOf(truth);
  gauge.viewpoint_direction = Eigen::Vector3d::UnitX();
  // A turn alone does not move a camera on the axis: those pairs have no baseline.
  const RigModelFit fit = FitRigModel(GridPairs(truth, true, true, false), gauge);
  EXPECT_FALSE(fit.determined);
  EXPECT_EQ(Sorted(fit.undetermined), Sorted({"camera_rotation_axial", "rail_azimuth"}))
      << fit.message;
}

TEST(RigModelFit, MalformedPairsAreRefused) {
  const TrueRig truth;
  std::vector<RigMotionPair> pairs = GridPairs(truth);
  pairs[2].t *= 250.0;  // a baseline in mm, not a direction
  EXPECT_THROW(FitRigModel(pairs, GaugeOf(truth)), std::invalid_argument);
  pairs = GridPairs(truth);
  pairs[0].R(0, 0) += 0.1;
  EXPECT_THROW(FitRigModel(pairs, GaugeOf(truth)), std::invalid_argument);
  pairs = GridPairs(truth);
  pairs[1].rotation_covariance(0, 0) = -1.0;
  EXPECT_THROW(FitRigModel(pairs, GaugeOf(truth)), std::invalid_argument);
  RigGauge along_axis = GaugeOf(truth);
  along_axis.viewpoint_direction = Eigen::Vector3d(0.0, 0.0, 2.0);
  EXPECT_THROW(FitRigModel(GridPairs(truth), along_axis), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
