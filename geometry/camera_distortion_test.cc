// Lens distortion in every camera model (camera.h): round trips over the whole mirror through a
// distorted lens, the pixels against the radial-tangential formula applied by hand, the lens's
// field (its fold), and the undistorted pixels in which the conics are exact.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/camera.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

using testing::MakeDistortedTestCamera;
using testing::MakeTestCamera;
using testing::TestDistortion;
using testing::WithDistortion;

// A round trip through the Newton undistortion (converged to ~1e-15 relative) loses a few ulps
// more than the undistorted one: pixels ~1e3, 1e-9 px is ~1e4 ulps of slack.
constexpr double kPixelTolerance = 1e-9;
constexpr double kBearingTolerance = 1e-12;
// The hand formula below and Camera::Project round differently: 1e-9 px is far below any
// distortion tested (tens of pixels) and far above rounding (~1e-13 px).
constexpr double kFormulaTolerancePx = 1e-9;

template <typename Model>
class DistortedCameraTest : public ::testing::Test {};
using Models = ::testing::Types<HyperbolicModel, EllipticModel, ParabolicModel, UnifiedModel>;
TYPED_TEST_SUITE(DistortedCameraTest, Models);

Eigen::Vector3d RandomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
}

TYPED_TEST(DistortedCameraTest, SceneToPixelToBearingRoundTripOverWholeSphere) {
  const Camera cam = MakeDistortedTestCamera<TypeParam>();
  ASSERT_TRUE(cam.has_distortion());
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  int imaged = 0, beyond_90_deg = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d d = RandomDirection(rng);
    Eigen::Vector2d u;
    if (!cam.Project(2000.0 * d, &u)) continue;
    ++imaged;
    beyond_90_deg += d.z() > 0.0;
    Eigen::Vector3d bearing, m, m_back;
    ASSERT_TRUE(cam.Bearing(u, &bearing)) << "u = " << u.transpose();
    EXPECT_NEAR((bearing - d).norm(), 0.0, kBearingTolerance) << "u = " << u.transpose();
    ASSERT_TRUE(cam.MirrorPoint(d, &m));
    ASSERT_TRUE(cam.Backproject(u, &m_back));
    EXPECT_NEAR((m - m_back).norm(), 0.0, 1e-12 * std::max(1.0, m.norm()));
    Eigen::Vector2d u_back;
    ASSERT_TRUE(cam.Project(bearing, &u_back));
    EXPECT_NEAR((u_back - u).norm(), 0.0, kPixelTolerance * std::max(1.0, u.norm() / 1e3))
        << "u = " << u.transpose();
  }
  EXPECT_GT(imaged, 2000) << "the test camera sees too little of the sphere";
  EXPECT_GT(beyond_90_deg, 100) << "no ray beyond 90 degrees from the axis was tested";
}

TYPED_TEST(DistortedCameraTest, PixelToBearingToPixelRoundTripOverWholeImage) {
  const Camera cam = MakeDistortedTestCamera<TypeParam>();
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
  // The unified lens's fold bounds its image to a disc of ~220 px radius (~2400 grid pixels).
  EXPECT_GT(on_mirror, TypeParam::kId == ModelId::kUnified ? 2000 : 5000);
}

// Ground truth: the distorted pixel is K [D(w); 1] with w the undistorted camera's lens point
// (K^-1 of its pixel), D the formula of lens_distortion.h written out here on w / LensScale.
TYPED_TEST(DistortedCameraTest, PixelsMoveByWhatTheFormulaSays) {
  const Camera plain = MakeTestCamera<TypeParam>();
  const Camera cam = MakeDistortedTestCamera<TypeParam>();
  const RadTan d = TestDistortion(TypeParam::kId);
  const double scale = cam.lens_scale();
  EXPECT_EQ(scale, TypeParam::kId == ModelId::kParabolic ? plain.mirror_params()[0] : 1.0);
  std::mt19937_64 rng(testing::SeedFromTestName());
  const Eigen::Matrix3d K_inv = cam.K().inverse();
  double largest_shift = 0.0;
  int compared = 0;
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector3d X = 1500.0 * RandomDirection(rng);
    Eigen::Vector2d u0, u;
    if (!plain.Project(X, &u0) || !cam.Project(X, &u)) continue;
    const Eigen::Vector3d n = K_inv * u0.homogeneous();
    const double x = n.x() / scale, y = n.y() / scale, r2 = x * x + y * y;
    const double radial = 1.0 + d[0] * r2 + d[1] * r2 * r2;
    const double xd = x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x);
    const double yd = y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y;
    const Eigen::Vector3d expected = cam.K() * Eigen::Vector3d(scale * xd, scale * yd, 1.0);
    EXPECT_NEAR((u - expected.head<2>()).norm(), 0.0, kFormulaTolerancePx)
        << "X = " << X.transpose();
    largest_shift = std::max(largest_shift, (u - u0).norm());
    ++compared;
  }
  EXPECT_GT(compared, 1000);
  EXPECT_GT(largest_shift, 10.0) << "the test distortion moves no pixel by more than 10 px";
  // The undistorted pixels are the plain camera's pixels.
  RowMatrixX3d X(200, 3);
  for (int i = 0; i < X.rows(); ++i) X.row(i) = 1500.0 * RandomDirection(rng).transpose();
  const RowMatrixX2d u_plain = plain.Project(X);
  const RowMatrixX2d u_undistorted = cam.UndistortPixel(cam.Project(X));
  const RowMatrixX2d u_again = cam.DistortPixel(u_undistorted);
  for (int i = 0; i < X.rows(); ++i) {
    if (!u_plain.row(i).allFinite() || !u_undistorted.row(i).allFinite()) continue;
    EXPECT_NEAR((u_undistorted.row(i) - u_plain.row(i)).norm(), 0.0, kPixelTolerance);
    EXPECT_NEAR((u_again.row(i) - cam.Project(X).row(i)).norm(), 0.0, kPixelTolerance);
  }
}

// Without distortion the projection is the original u ~ K Rc r, to the bit.
TYPED_TEST(DistortedCameraTest, ZeroDistortionIsTheUndistortedCameraBitForBit) {
  const Camera plain = MakeTestCamera<TypeParam>();
  const Camera zero = WithDistortion(plain, {0.0, 0.0, 0.0, 0.0});
  EXPECT_FALSE(zero.has_distortion());
  std::mt19937_64 rng(testing::SeedFromTestName());
  const double* p = plain.mirror_params().data();
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d X = 1500.0 * RandomDirection(rng);
    Eigen::Vector3d m;
    Eigen::Vector2d u;
    if (!zero.MirrorPoint(X, &m) || !zero.Project(X, &u)) continue;
    Eigen::Vector3d r;
    TypeParam::RayFromMirror(p, m.data(), r.data());
    const Eigen::Vector3d uh = (plain.K() * plain.Rc()) * r;
    EXPECT_EQ(u.x(), uh.x() / uh.z());
    EXPECT_EQ(u.y(), uh.y() / uh.z());
    Eigen::Vector3d b_zero, b_plain;
    ASSERT_TRUE(zero.Bearing(u, &b_zero) && plain.Bearing(u, &b_plain));
    EXPECT_EQ(b_zero, b_plain);
  }
}

// The unified test lens folds at r^2 = 1.30 (k1 = -0.3, k2 = 0.02): past it, points are not
// imaged, and pixels beyond the fold's image have no ray.
TEST(DistortedUnifiedCamera, NothingIsImagedBeyondTheFold) {
  const Camera cam = MakeDistortedTestCamera<UnifiedModel>();
  const RadTan d = TestDistortion(ModelId::kUnified);
  const double fold2 = RadialFoldRadius2(d);
  EXPECT_NEAR(1.0 + 3.0 * d[0] * fold2 + 5.0 * d[1] * fold2 * fold2, 0.0, 1e-12);
  // Normalised radius x_s / (z_s + xi) along the x axis of the sphere: r = sin(t) / (cos(t) + xi).
  const double xi = cam.mirror_params()[0];
  const auto radius = [&](double t) { return std::sin(t) / (std::cos(t) + xi); };
  const auto direction = [](double t) { return Eigen::Vector3d(std::sin(t), 0.0, std::cos(t)); };
  // The angle at which the normalised radius is `r`, by bisection on the monotonic radius.
  const auto angle_at = [&](double r) {
    double lo = 0.0, hi = 2.0;
    for (int k = 0; k < 100; ++k) (radius(0.5 * (lo + hi)) < r ? lo : hi) = 0.5 * (lo + hi);
    return 0.5 * (lo + hi);
  };
  const double r_fold = std::sqrt(fold2);
  // Just inside the radial fold the tangential terms may fold the map first (the Jacobian's
  // determinant crosses zero a little earlier): 3 % inside is clear of both.
  Eigen::Vector2d inside, outside;
  EXPECT_TRUE(cam.Project(direction(angle_at(0.97 * r_fold)), &inside));
  EXPECT_FALSE(cam.Project(direction(angle_at(1.01 * r_fold)), &outside));
  // Radially, the image of the fold is where the distorted radius peaks: a pixel past that
  // peak is the image of no ray.
  const double peak = r_fold * (1.0 + d[0] * fold2 + d[1] * fold2 * fold2);
  const Eigen::Vector2d beyond = (cam.K() * Eigen::Vector3d(1.05 * peak, 0.0, 1.0)).head<2>();
  Eigen::Vector3d bearing;
  EXPECT_FALSE(cam.Bearing(beyond, &bearing));
  Eigen::Vector2d undistorted;
  EXPECT_FALSE(cam.UndistortPixel(beyond, &undistorted));
  EXPECT_TRUE(cam.Bearing(inside, &bearing));
}

TEST(DistortedCamera, RejectsNonFiniteDistortion) {
  const Camera plain = testing::PaperHyperbolic();
  try {
    WithDistortion(plain, {0.1, std::nan(""), 0.0, 0.0});
    FAIL() << "a NaN distortion was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("distortion must be 4 finite numbers"),
              std::string::npos)
        << error.what();
  }
  EXPECT_THROW(UnifiedCamera(1.0, plain.K(), {INFINITY, 0.0, 0.0, 0.0}), std::invalid_argument);
}

TEST(DistortedCamera, RimPixelsAreDistorted) {
  const Camera plain = testing::PaperHyperbolic();
  const Camera cam = WithDistortion(plain, TestDistortion(ModelId::kHyperbolic));
  const RowMatrixX2d rim = cam.RimPixels(36), rim_plain = plain.RimPixels(36);
  ASSERT_EQ(rim.rows(), 36);
  for (int k = 0; k < rim.rows(); ++k) {
    Eigen::Vector2d expected;
    ASSERT_TRUE(cam.DistortPixel(rim_plain.row(k).transpose(), &expected));
    EXPECT_NEAR((rim.row(k).transpose() - expected).norm(), 0.0, kPixelTolerance);
    EXPECT_GT((rim.row(k) - rim_plain.row(k)).norm(), 5.0);  // barrel: pulled in by ~17 px
  }
}

TEST(MakeCamera, RefusesAWrongParameterCountAndAUnifiedRim) {
  const Eigen::Matrix3d K = testing::PaperHyperbolic().K();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_THROW(MakeCamera(ModelId::kHyperbolic, {28.1}, K, I, kNoRim, {}), std::invalid_argument);
  EXPECT_THROW(MakeCamera(ModelId::kUnified, {1.0}, K, I, 30.0, {}), std::invalid_argument);
  const Camera cam = MakeCamera(ModelId::kParabolic, {20.0}, K, I, 40.0, {0.01, 0, 0, 0});
  EXPECT_EQ(cam.model(), ModelId::kParabolic);
  EXPECT_EQ(cam.distortion()[0], 0.01);
}

}  // namespace
}  // namespace omnipolar
