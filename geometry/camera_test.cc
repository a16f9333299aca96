#include "geometry/camera.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

using testing::MakeTestCamera;
using testing::RotationAbout;

// A round trip loses a few ulps per step; pixels are ~1e3, so 1e-9 px is ~1e4 ulps of slack.
constexpr double kPixelTolerance = 1e-9;
constexpr double kBearingTolerance = 1e-12;

template <typename Model>
class CameraModelTest : public ::testing::Test {};
using Models = ::testing::Types<HyperbolicModel, EllipticModel, ParabolicModel, UnifiedModel>;
TYPED_TEST_SUITE(CameraModelTest, Models);

// Directions all over the sphere: wherever one is imaged, its pixel must come back to it.
TYPED_TEST(CameraModelTest, SceneToPixelToBearingRoundTripOverWholeSphere) {
  const Camera cam = MakeTestCamera<TypeParam>();
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  int imaged = 0, beyond_90_deg = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    Eigen::Vector2d u;
    if (!cam.Project(2000.0 * d, &u)) continue;
    ++imaged;
    // More than 90 degrees from the camera's side of the axis (-z for the convex mirrors).
    beyond_90_deg += d.z() > 0.0;
    Eigen::Vector3d bearing, m, m_back;
    ASSERT_TRUE(cam.Bearing(u, &bearing)) << "u = " << u.transpose();
    EXPECT_NEAR((bearing - d).norm(), 0.0, kBearingTolerance) << "u = " << u.transpose();
    ASSERT_TRUE(cam.MirrorPoint(d, &m));
    ASSERT_TRUE(cam.Backproject(u, &m_back));
    EXPECT_NEAR((m - m_back).norm(), 0.0, 1e-12 * std::max(1.0, m.norm()));
    Eigen::Vector2d u_back;
    ASSERT_TRUE(cam.Project(bearing, &u_back));
    // Far out (the sphere model's pixels grow without bound) the tolerance grows with |u|.
    EXPECT_NEAR((u_back - u).norm(), 0.0, kPixelTolerance * std::max(1.0, u.norm() / 1e3))
        << "u = " << u.transpose();
  }
  EXPECT_GT(imaged, 2000) << "the test camera sees too little of the sphere";
  EXPECT_GT(beyond_90_deg, 100) << "no ray beyond 90 degrees from the axis was tested";
}

// Pixels on a grid: every pixel that back-projects must project back to itself.
TYPED_TEST(CameraModelTest, PixelToBearingToPixelRoundTripOverWholeImage) {
  const Camera cam = MakeTestCamera<TypeParam>();
  int on_mirror = 0;
  for (double v = -200.0; v <= 1224.0; v += 8.0) {
    for (double u = -200.0; u <= 1224.0; u += 8.0) {
      const Eigen::Vector2d pixel(u, v);
      Eigen::Vector3d bearing;
      if (!cam.Bearing(pixel, &bearing)) continue;
      ++on_mirror;
      Eigen::Vector2d back;
      ASSERT_TRUE(cam.Project(bearing, &back)) << "pixel " << pixel.transpose();
      EXPECT_NEAR((back - pixel).norm(), 0.0, kPixelTolerance) << "pixel " << pixel.transpose();
    }
  }
  EXPECT_GT(on_mirror, 5000);
}

// Near the axis the naive roots cancel; the mirror point must keep full relative precision.
TYPED_TEST(CameraModelTest, PrecisionNearTheAxis) {
  const Camera cam = MakeTestCamera<TypeParam>();
  for (double tiny : {1e-3, 1e-7, 1e-11}) {
    // The mirrors image the -z axis; the sphere model's image centre is +z.
    const double axis = TypeParam::kId == ModelId::kUnified ? 1.0 : -1.0;
    const Eigen::Vector3d X = Eigen::Vector3d(tiny, 0.5 * tiny, axis).normalized();
    Eigen::Vector3d m;
    ASSERT_TRUE(cam.MirrorPoint(X, &m)) << "tiny " << tiny;
    // m is parallel to X: its x/y ratio and its x/|m| ratio keep their exact values.
    EXPECT_NEAR(m.x() / m.y(), 2.0, 1e-12);
    EXPECT_NEAR(m.x() / (TypeParam::kBearingSign * m.norm() * X.x()), 1.0, 1e-12);
    // Through pixels (~1e3, so ~1e-13 px of rounding) the offset from the axis image,
    // ~1e3 * tiny px, keeps a relative precision of ~1e-16 / tiny.
    Eigen::Vector2d u;
    ASSERT_TRUE(cam.Project(X, &u));
    Eigen::Vector3d back;
    ASSERT_TRUE(cam.Bearing(u, &back));
    EXPECT_NEAR(back.x() / X.x(), 1.0, 1e-14 / tiny + 1e-12) << "tiny " << tiny;
  }
}

TYPED_TEST(CameraModelTest, NotImagedGivesFalseAndNaNRows) {
  const Camera cam = MakeTestCamera<TypeParam>();
  // Far off the image, except for the sphere model with xi < 1, which images the whole plane.
  RowMatrixX2d far(2, 2);
  far << 1e7, 1e7, std::nan(""), 3.0;
  const RowMatrixX3d m = cam.Backproject(far);
  EXPECT_TRUE(m.row(1).array().isNaN().all()) << m;
  if (TypeParam::kId != ModelId::kUnified) {
    EXPECT_TRUE(m.row(0).array().isNaN().all()) << m;
  }
  RowMatrixX3d X(1, 3);
  X << 0.0, 0.0, 0.0;
  EXPECT_TRUE(cam.Project(X).array().isNaN().all());
}

TEST(HyperbolicCamera, BlindAboveTheAsymptoteAndOutsideTheRim) {
  const HyperbolicCamera cam = testing::PaperHyperbolic();
  Eigen::Vector2d u;
  // sin(elevation) > a / e: the ray passes above the mirror.
  EXPECT_FALSE(cam.Project(Eigen::Vector3d(0.1, 0.0, 1.0), &u));
  // Mirror point on the sheet but beyond the 30 mm rim: elevation just below the asymptote.
  const double asymptote = std::asin(28.1 / std::hypot(28.1, 23.4));
  EXPECT_FALSE(
      cam.Project(Eigen::Vector3d(std::cos(asymptote - 1e-3), 0, std::sin(asymptote - 1e-3)), &u));
  // The mirror's vertex, straight below F, is at z = a - e.
  Eigen::Vector3d m;
  ASSERT_TRUE(cam.MirrorPoint(Eigen::Vector3d(0, 0, -5.0), &m));
  EXPECT_NEAR(m.z(), 28.1 - std::hypot(28.1, 23.4), 1e-12);
}

TEST(EllipticCamera, MirrorPointIsBehindTheViewpoint) {
  const EllipticCamera cam = testing::TestElliptic();
  Eigen::Vector3d m;
  const Eigen::Vector3d X(300.0, 100.0, -200.0);
  ASSERT_TRUE(cam.MirrorPoint(X, &m));
  EXPECT_LT(m.dot(X), 0.0);  // lambda < 0
  const double e = std::sqrt(30.0 * 30.0 - 20.0 * 20.0);
  EXPECT_NEAR(std::pow(m.z() + e, 2) / 900.0 + m.head<2>().squaredNorm() / 400.0, 1.0, 1e-12);
}

TEST(ParabolicCamera, MirrorPointOnParaboloid) {
  const ParabolicCamera cam = testing::TestParabolic();
  Eigen::Vector3d m;
  ASSERT_TRUE(cam.MirrorPoint(Eigen::Vector3d(1.0, 2.0, 0.5), &m));
  EXPECT_NEAR(m.z(), m.head<2>().squaredNorm() / 40.0 - 10.0, 1e-12);
}

TEST(UnifiedCamera, MatchesOpenCvOmnidirFormula) {
  const UnifiedCamera cam = testing::TestUnified();
  const Eigen::Vector3d X(0.3, -0.2, 0.5);
  const Eigen::Vector3d Xs = X.normalized();
  const double x = Xs.x() / (Xs.z() + 0.9), y = Xs.y() / (Xs.z() + 0.9);
  Eigen::Vector2d u;
  ASSERT_TRUE(cam.Project(X, &u));
  EXPECT_NEAR(u.x(), 300.0 * x + 0.2 * y + 512.0, 1e-9);
  EXPECT_NEAR(u.y(), 301.0 * y + 510.0, 1e-9);
}

TEST(CameraValidation, RejectsBadParameters) {
  const Eigen::Matrix3d K = testing::PaperHyperbolic().K();
  EXPECT_THROW(HyperbolicCamera(-1.0, 23.4, K), std::invalid_argument);
  EXPECT_THROW(EllipticCamera(20.0, 30.0, K), std::invalid_argument);
  Eigen::Matrix3d not_rotation = Eigen::Matrix3d::Identity();
  not_rotation(0, 1) = 0.1;
  EXPECT_THROW(HyperbolicCamera(28.1, 23.4, K, not_rotation), std::invalid_argument);
  EXPECT_THROW(ParabolicCamera(20.0, K, RotationAbout({1, 0, 0}, 0.1)), std::invalid_argument);
  Eigen::Matrix3d projective = K;
  projective(2, 0) = 0.01;
  EXPECT_THROW(HyperbolicCamera(28.1, 23.4, projective), std::invalid_argument);
  EXPECT_THROW(HyperbolicCamera(28.1, 23.4, K, Eigen::Matrix3d::Identity(), -3.0),
               std::invalid_argument);
  try {
    EllipticCamera(20.0, 30.0, K);
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("b < a"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace omnipolar
