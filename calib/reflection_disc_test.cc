// The camera's reflection found in sim frames of exact and misplaced cameras: its edge points
// lie on the model's edge (alignment_model.h: DiscPixels, checked against the sim's own optics
// in alignment_model_test.cc), with sensor noise on.
#include "calib/reflection_disc.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "calib/alignment_model.h"
#include "calib/rim_fit.h"
#include "capture/sim/noncentral_renderer.h"
#include "capture/sim/sim_backend.h"

namespace omnipolar {
namespace {

constexpr double kDeg = M_PI / 180.0;
// The sim renders one ray a pixel (no antialiasing), so each edge point carries up to half a
// pixel of staircase (rms ~0.3 px) and the floor's texture just outside the disc moves the
// steepest point a little; the fitted centre averages ~180 of them (0.03 px of noise) but not
// the texture's pull, hence 0.2 px.
constexpr double kPointRmsPx = 0.35;
constexpr double kCentrePx = 0.2;

double CurveDistance(const RowMatrixX2d& curve, const Eigen::Vector2d& p) {
  double best = 1e9;
  for (Eigen::Index i = 0; i < curve.rows(); ++i) {
    const Eigen::Vector2d a = curve.row(i).transpose();
    const Eigen::Vector2d b = curve.row((i + 1) % curve.rows()).transpose();
    const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    best = std::min(best, (p - (a + t * (b - a))).norm());
  }
  return best;
}

TEST(ReflectionDisc, FindsTheEdgeOfTheCamerasReflectionWhereTheModelPutsIt) {
  const auto camera = capture::DefaultSimCamera();
  const auto scene = std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 0);
  capture::SceneRendererOptions noisy;
  noisy.noise_grey_levels = 1.0;
  const std::pair<Eigen::Vector3d, Eigen::Vector2d> cases[] = {
      {{0, 0, 0}, {0, 0}}, {{1.8, -1.2, 2.5}, {0.8, -0.6}}, {{-2, 2, -3}, {-1, 1}}};
  for (const auto& [offset, tilt_deg] : cases) {
    capture::SimTruth truth;
    truth.offset_mm = offset;
    truth.tilt_rad = tilt_deg * kDeg;
    truth.camera_radius_mm = offset.isZero() ? 15.0 : 0.0;  // exercise the non-default
    capture::NonCentralRenderer sim(*camera, truth, 1024, 1024, scene, noisy);
    cv::Mat image(1024, 1024, CV_8UC1);
    sim.Render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), image.data, 1024, 3);
    Misplacement m;
    m.offset_mm = offset;
    m.tilt_rad = tilt_deg * kDeg;
    const MisplacedCamera model(*camera, m, {}, truth.camera_radius_mm);
    const RowMatrixX2d edge = model.DiscPixels(720);
    // Guessed from the believed (exact) camera, moved by the fitted rim's shift from the
    // believed rim, as the alignment does (both move together with the lens).
    const MisplacedCamera believed(*camera, Misplacement{});
    const RowMatrixX2d guess = believed.DiscPixels(72);
    RimOptions rim_options;
    rim_options.fit_ellipse = true;
    const auto rim = FitRim(image, rim_options);
    ASSERT_TRUE(rim);
    const Eigen::Vector2d rim_shift =
        rim->ellipse->ellipse.center - believed.RimPixels(72).colwise().mean().transpose();
    const Eigen::Vector2d guess_centre = guess.colwise().mean().transpose() + rim_shift;
    const double guess_radius =
        (guess.rowwise() - guess_centre.transpose()).rowwise().norm().mean();
    const auto fit = FitReflectionDisc(image, guess_centre, guess_radius);
    ASSERT_TRUE(fit) << offset.transpose();
    ASSERT_GT(fit->points.rows(), 120);
    double ss = 0.0;
    for (Eigen::Index i = 0; i < fit->points.rows(); ++i) {
      ss += std::pow(CurveDistance(edge, fit->points.row(i).transpose()), 2);
    }
    EXPECT_LT(std::sqrt(ss / fit->points.rows()), kPointRmsPx) << offset.transpose();
    const Eigen::Vector2d true_centre = edge.colwise().mean().transpose();
    EXPECT_LT((fit->ellipse.ellipse.center - true_centre).norm(), kCentrePx) << offset.transpose();
  }
}

TEST(ReflectionDisc, SaysWhenThereIsNoDiscAndRefusesBadGuesses) {
  cv::Mat flat(512, 512, CV_8UC1, cv::Scalar(120));
  EXPECT_FALSE(FitReflectionDisc(flat, {256, 256}, 60.0));
  EXPECT_THROW(FitReflectionDisc(flat, {256, 256}, 1.0), std::invalid_argument);
  DiscOptions bad;
  bad.num_rays = 3;
  EXPECT_THROW(FitReflectionDisc(flat, {256, 256}, 60.0, bad), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
