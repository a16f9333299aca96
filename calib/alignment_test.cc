#include "calib/alignment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "calib/reflection_disc.h"
#include "calib/rim_fit.h"
#include "calib/rim_synthetic.h"
#include "capture/sim/noncentral_renderer.h"
#include "capture/sim/sim_backend.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

constexpr double kDeg = M_PI / 180.0;

HyperbolicCamera PaperCamera() {
  Eigen::Matrix3d K;
  K << 1235.0, 0.0, 511.5, 0.0, 1235.0, 511.5, 0.0, 0.0, 1.0;
  return HyperbolicCamera(28.1, 23.4, K, Eigen::Matrix3d::Identity(), 30.0);
}

Misplacement Truth() {
  Misplacement m;
  m.offset_mm = Eigen::Vector3d(0.3, -0.2, -0.4);
  m.tilt_rad = Eigen::Vector2d(0.2 * kDeg, -0.1 * kDeg);
  return m;
}

// Targets at known directions (elevations -50..+10 deg, every 30 deg of azimuth), seen by the
// misplaced camera with `noise_px` of detection noise.
void Features(const MisplacedCamera& cam, double noise_px, std::mt19937_64& rng,
              AlignmentObservations* obs) {
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<Eigen::Vector2d> px;
  std::vector<Eigen::Vector3d> dirs;
  for (double e = -50; e <= 10; e += 15) {
    for (double a = 0; a < 360; a += 30) {
      const Eigen::Vector3d d(std::cos(e * kDeg) * std::cos(a * kDeg),
                              std::cos(e * kDeg) * std::sin(a * kDeg), std::sin(e * kDeg));
      Eigen::Vector2d u;
      if (!cam.ProjectDirection(d, &u)) continue;
      px.push_back(u + Eigen::Vector2d(noise(rng), noise(rng)));
      dirs.push_back(d);
    }
  }
  obs->feature_pixels.resize(px.size(), 2);
  obs->feature_directions.resize(px.size(), 3);
  for (size_t i = 0; i < px.size(); ++i) {
    obs->feature_pixels.row(i) = px[i].transpose();
    obs->feature_directions.row(i) = dirs[i].transpose();
  }
}

// The rim ellipse of the misplaced camera: fitted to its exact rim pixels.
Ellipse RimEllipse(const MisplacedCamera& cam) {
  const RowMatrixX2d rim = cam.RimPixels(720);
  const auto circle = KasaCircle(rim);
  const auto fit = GeometricEllipseFit(rim, *circle, 0.0);
  return fit->ellipse;
}

TEST(Alignment, RimAndFeaturesRecoverOffsetAndTiltFromARenderedImage) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const HyperbolicCamera nominal = PaperCamera();
  const MisplacedCamera truth(nominal, Truth());
  // Render the misplaced camera's rim into an image and fit it, as on a live frame.
  const Ellipse exact = RimEllipse(truth);
  RimImageSpec spec;
  spec.center = exact.center;
  spec.semi_major = exact.semi_major, spec.semi_minor = exact.semi_minor;
  spec.angle_rad = exact.angle_rad;
  spec.seed = static_cast<unsigned>(seed);
  RimOptions rim_options;
  rim_options.fit_ellipse = true;
  const auto rim = FitRim(RenderRimImage(spec), rim_options);
  ASSERT_TRUE(rim && rim->ellipse);
  AlignmentObservations obs;
  obs.rim = rim->ellipse->ellipse;
  // The rim fit's own sigma is ~0.01 px, but its radius carries a blur bias of a few 0.01 px
  // (rim_fit_test.cc); 0.1 px per model sample keeps the covariance honest about that.
  obs.rim_sigma_px = 0.1;
  obs.feature_sigma_px = 0.2;
  Features(truth, 0.2, rng, &obs);
  ASSERT_GT(obs.feature_pixels.rows(), 40);
  const AlignmentResult result = Align(nominal, obs);
  ASSERT_TRUE(result.usable) << result.message;
  const Misplacement& m = result.misplacement;
  // Tolerances: 4 sigma of the reported covariance, which this test also checks is honest by
  // being met; and absolute bounds an assembler cares about (0.05 mm, 0.03 deg).
  for (int i = 0; i < 3; ++i) {
    const double sigma = std::sqrt(result.covariance(i, i));
    EXPECT_NEAR(m.offset_mm(i), Truth().offset_mm(i), std::max(4.0 * sigma, 1e-3)) << i;
    EXPECT_NEAR(m.offset_mm(i), Truth().offset_mm(i), 0.05) << i;
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(m.tilt_rad(i) / kDeg, Truth().tilt_rad(i) / kDeg, 0.03) << i;
  }
  EXPECT_LT(result.feature_rms_px, 0.4);
  const auto advice = AlignmentAdvice(result);
  ASSERT_FALSE(advice.empty());
  EXPECT_NE(advice[0].find("towards the mirror"), std::string::npos) << advice[0];
}

// The rim alone fixes the axial offset but not lateral offset against tilt: the covariance
// must say so (a large sigma), rather than report a precise wrong split.
TEST(Alignment, RimAloneCannotSeparateShiftFromTilt) {
  const HyperbolicCamera nominal = PaperCamera();
  const MisplacedCamera truth(nominal, Truth());
  AlignmentObservations obs;
  obs.rim = RimEllipse(truth);
  const AlignmentResult result = Align(nominal, obs);
  ASSERT_TRUE(result.usable) << result.message;
  EXPECT_NEAR(result.misplacement.offset_mm.z(), Truth().offset_mm.z(), 0.01);
  // sigma of the lateral offset from the rim alone: at least 10x what features give (0.05 mm).
  EXPECT_GT(std::sqrt(result.covariance(0, 0)), 0.5);
  // ... and the advice does not send the assembler along that direction, but says so.
  int undetermined = 0;
  for (const std::string& line : AlignmentAdvice(result)) {
    const bool sideways =
        line.rfind("move the camera", 0) == 0 && line.find(" along ") != std::string::npos;
    EXPECT_FALSE(sideways) << line;
    EXPECT_NE(line.rfind("tilt the camera", 0), 0u) << line;
    undetermined += line.find("not determined") != std::string::npos;
  }
  EXPECT_GE(undetermined, 1);
}

// The joint estimate on a frame of the non-central sim: the rim's and the reflection's edge
// points found in the image, target points at known finite positions seen through the true
// camera (the sim's own optics, cast and reflected) with 0.15 px of noise.
TEST(Alignment, RimDiscAndTargetPointsRecoverAMisplacementFromASimFrame) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const Camera& camera = *capture::DefaultSimCamera();
  capture::SimTruth truth;
  truth.offset_mm = Eigen::Vector3d(1.3, -0.7, 2.2);
  truth.tilt_rad = Eigen::Vector2d(0.6, -0.8) * kDeg;
  capture::SceneRendererOptions noisy;
  noisy.noise_grey_levels = 1.0;
  capture::NonCentralRenderer sim(
      camera, truth, 1024, 1024,
      std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 0), noisy);
  cv::Mat image(1024, 1024, CV_8UC1);
  sim.Render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), image.data, 1024, 0);

  AlignmentObservations obs;
  RimOptions rim_options;
  rim_options.fit_ellipse = true;
  const auto rim = FitRim(image, rim_options);
  ASSERT_TRUE(rim);
  obs.rim_points = rim->points;
  const MisplacedCamera believed(camera, Misplacement{});
  const RowMatrixX2d disc_guess = believed.DiscPixels(72);
  const Eigen::Vector2d shift =
      rim->ellipse->ellipse.center - believed.RimPixels(72).colwise().mean().transpose();
  const Eigen::Vector2d centre = disc_guess.colwise().mean().transpose() + shift;
  const double radius =
      (disc_guess.rowwise() - disc_guess.colwise().mean()).rowwise().norm().mean();
  const auto disc = FitReflectionDisc(image, centre, radius);
  ASSERT_TRUE(disc);
  obs.disc_points = disc->points;
  // Target points: rays of a pixel grid, cast by the sim, 1.5-4 m out.
  std::normal_distribution<double> noise(0.0, 0.15);
  std::vector<Eigen::Vector2d> px;
  std::vector<Eigen::Vector3d> points;
  for (int v = 40; v < 1024; v += 90) {
    for (int u = 40; u < 1024; u += 90) {
      Eigen::Vector3d origin, direction;
      if (sim.optics().CastPixel(Eigen::Vector2d(u, v), &origin, &direction) !=
          capture::RayKind::kScene) {
        continue;
      }
      px.emplace_back(u + noise(rng), v + noise(rng));
      points.push_back(origin + (1500.0 + 25.0 * (u % 100)) * direction);
    }
  }
  ASSERT_GT(px.size(), 40u);
  obs.target_pixels.resize(px.size(), 2);
  obs.target_points.resize(px.size(), 3);
  for (size_t i = 0; i < px.size(); ++i) {
    obs.target_pixels.row(i) = px[i].transpose();
    obs.target_points.row(i) = points[i].transpose();
  }
  obs.rim_sigma_px = obs.disc_sigma_px = 0.3;
  obs.target_sigma_px = 0.15;
  const AlignmentResult result = Align(camera, obs);
  ASSERT_TRUE(result.usable) << result.message;
  // The assembler's tolerances (0.1 mm, 0.05 deg) with room to spare: a quarter of them.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(result.misplacement.offset_mm(i), truth.offset_mm(i), 0.025) << i;
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(result.misplacement.tilt_rad(i) / kDeg, truth.tilt_rad(i) / kDeg, 0.0125) << i;
  }
  EXPECT_NEAR(result.camera_radius_mm, capture::DefaultCameraRadiusMm(camera), 0.1);
  EXPECT_LT(result.target_rms_px, 0.2);
  EXPECT_LT(result.rim_rms_px, 0.4);
  EXPECT_LT(result.disc_rms_px, 0.4);
}

// An uncalibrated lens is estimated with the misplacement: exact observations of a misplaced,
// distorted camera (its rim, its reflection's edge and target points 1.5-4 m out, with 0.15 px
// of noise on the targets), fitted from no lens at all.
TEST(Alignment, AnUnknownLensIsFittedWithTheMisplacement) {
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const HyperbolicCamera nominal = PaperCamera();
  const RadTan lens{-0.05, 0.01, 0.001, -0.001};
  const MisplacedCamera truth(nominal, Truth(), lens);
  AlignmentObservations obs;
  obs.rim_points = truth.RimPixels(360);
  obs.disc_points = truth.DiscPixels(180);
  std::normal_distribution<double> noise(0.0, 0.15);
  std::vector<Eigen::Vector2d> px;
  std::vector<Eigen::Vector3d> points;
  for (double e = -50; e <= 10; e += 10) {
    for (double a = 0; a < 360; a += 20) {
      const double range = 1500.0 + 100.0 * std::fmod(a, 25.0);
      const Eigen::Vector3d X =
          range * Eigen::Vector3d(std::cos(e * kDeg) * std::cos(a * kDeg),
                                  std::cos(e * kDeg) * std::sin(a * kDeg), std::sin(e * kDeg));
      Eigen::Vector2d u;
      if (!truth.ProjectPoint(X, &u)) continue;
      px.emplace_back(u + Eigen::Vector2d(noise(rng), noise(rng)));
      points.push_back(X);
    }
  }
  ASSERT_GT(px.size(), 60u);
  obs.target_pixels.resize(px.size(), 2);
  obs.target_points.resize(px.size(), 3);
  for (size_t i = 0; i < px.size(); ++i) {
    obs.target_pixels.row(i) = px[i].transpose();
    obs.target_points.row(i) = points[i].transpose();
  }
  obs.rim_sigma_px = obs.disc_sigma_px = 0.3;
  obs.target_sigma_px = 0.15;
  obs.fit_distortion = true;
  const AlignmentResult result = Align(nominal, obs);
  ASSERT_TRUE(result.usable) << result.message;
  // The assembler's tolerances (0.1 mm, 0.05 deg) with room to spare: a quarter of them.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(result.misplacement.offset_mm(i), Truth().offset_mm(i), 0.025) << i;
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(result.misplacement.tilt_rad(i) / kDeg, Truth().tilt_rad(i) / kDeg, 0.0125) << i;
  }
  // The lens within 4 of its own sigmas, and those sigmas finite and small enough to mean it.
  for (int i = 0; i < 4; ++i) {
    const double sigma = std::sqrt(result.distortion_covariance(i, i));
    ASSERT_TRUE(std::isfinite(sigma)) << i;
    EXPECT_NEAR(result.distortion[i], lens[i], 4.0 * sigma) << i;
    EXPECT_LT(sigma, i < 2 ? 0.05 : 5e-4) << i;
  }
  EXPECT_LT(result.target_rms_px, 0.2);
  // Without target points the lens cannot be told from the axial offset: refused.
  AlignmentObservations rim_only;
  rim_only.rim_points = obs.rim_points;
  rim_only.fit_distortion = true;
  EXPECT_THROW(Align(nominal, rim_only), std::invalid_argument);
}

TEST(Alignment, APriorKeepsAnOpenValleyShortAndTheCovarianceSaysSo) {
  const HyperbolicCamera nominal = PaperCamera();
  const MisplacedCamera truth(nominal, Truth());
  AlignmentObservations obs;
  obs.rim_points = truth.RimPixels(360);
  obs.rim_sigma_px = 0.3;  // a rendered rim's edge points (rim_fit_test.cc)
  obs.prior_sigma << 4.0, 4.0, 6.0, 2.0 * kDeg, 2.0 * kDeg;
  obs.max_iterations = 30;
  const AlignmentResult result = Align(nominal, obs);
  ASSERT_TRUE(result.usable) << result.message;
  EXPECT_NE(result.message.find("CONVERGENCE"), std::string::npos) << result.message;
  EXPECT_NEAR(result.misplacement.offset_mm.z(), Truth().offset_mm.z(), 0.01);
  // Lateral offset: open (only the rim's second-order shape speaks to it), and never more
  // open than the prior.
  EXPECT_GT(std::sqrt(result.covariance(0, 0)), 0.5);
  EXPECT_LT(std::sqrt(result.covariance(0, 0)), 4.0 + 1e-9);
  for (const std::string& line : AlignmentAdvice(result)) {
    EXPECT_FALSE(line.rfind("move the camera", 0) == 0 && line.find(" along ") != std::string::npos)
        << line;
    EXPECT_NE(line.rfind("tilt the camera", 0), 0u) << line;
  }
}

TEST(Alignment, AdviceNamesUnitsAndDirections) {
  AlignmentResult r;
  r.misplacement.offset_mm = Eigen::Vector3d(0.0, 0.25, -0.4);
  r.misplacement.tilt_rad = Eigen::Vector2d(0.2 * kDeg, 0.0);
  const auto advice = AlignmentAdvice(r);
  ASSERT_EQ(advice.size(), 3u);
  EXPECT_EQ(advice[0], "move the camera 0.40 mm towards the mirror");
  EXPECT_EQ(advice[1], "move the camera 0.25 mm along -y");
  EXPECT_EQ(advice[2], "tilt the camera -0.20 deg about x");
  EXPECT_EQ(AlignmentAdvice(AlignmentResult{})[0], "aligned within tolerance");
}

TEST(Alignment, RefusesAParabolicCamera) {
  Eigen::Matrix3d K;
  K << 300, 0, 512, 0, 300, 512, 0, 0, 1;
  const ParabolicCamera para(20.0, K, Eigen::Matrix3d::Identity(), 40.0);
  AlignmentObservations obs;
  obs.rim = Ellipse{{512, 512}, 400, 400, 0};
  EXPECT_THROW(Align(para, obs), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
