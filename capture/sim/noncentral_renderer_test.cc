// The non-central sim against the central one and against independent geometry: with an exact
// truth its optics are the believed camera's (rays, mirror points, the rim, the disc) and its
// image the central renderer's; a misplaced lens moves the rim and the camera's reflection where
// direct projection of the rim and of the camera's body puts them.
#include "capture/sim/noncentral_renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "capture/sim/sim_backend.h"

namespace omnipolar::capture {
namespace {

constexpr int kSide = 1024;
constexpr double kDeg = M_PI / 180.0;
// Double-precision optics against the closed forms of the geometry core: rounding only.
constexpr double kRayTolerance = 1e-9;

std::shared_ptr<const Scene> Room() {
  static const auto scene = std::make_shared<const Scene>(SceneKind::kRoom, 0);
  return scene;
}

SceneRendererOptions Options(double noise = 0.0) {
  SceneRendererOptions o;
  o.noise_grey_levels = noise;
  return o;
}

SimTruth Misplaced(const Eigen::Vector3d& offset_mm, const Eigen::Vector2d& tilt_deg,
                   const RadTan& distortion = {}) {
  SimTruth truth;
  truth.offset_mm = offset_mm;
  truth.tilt_rad = tilt_deg * kDeg;
  truth.distortion = distortion;
  return truth;
}

TEST(MirrorOptics, AnExactTruthCastsTheBelievedCamerasRaysFromItsMirrorPoints) {
  const Camera& camera = *DefaultSimCamera();
  const MirrorOptics optics(camera, SimTruth{});
  int scene = 0;
  for (int v = 0; v < kSide; v += 37) {
    for (int u = 0; u < kSide; u += 41) {
      Eigen::Vector3d origin, direction, bearing, m;
      const RayKind kind = optics.CastPixel(Eigen::Vector2d(u, v), &origin, &direction);
      const bool imaged = camera.Bearing(Eigen::Vector2d(u, v), &bearing);
      // The central renderer's disc: bearings within 12 deg of the axis's (straight down).
      const bool disc = imaged && bearing.z() < -std::cos(kDefaultReflectionHalfAngleDeg * kDeg);
      ASSERT_EQ(kind == RayKind::kHousing, !imaged) << u << ", " << v;
      ASSERT_EQ(kind == RayKind::kReflection, disc) << u << ", " << v;
      if (kind != RayKind::kScene) continue;
      ++scene;
      ASSERT_TRUE(camera.Backproject(Eigen::Vector2d(u, v), &m));
      EXPECT_LT((origin - m).norm(), kRayTolerance * 100.0) << u << ", " << v;
      EXPECT_LT((direction - bearing).norm(), kRayTolerance) << u << ", " << v;
    }
  }
  EXPECT_GT(scene, 300);
}

TEST(MirrorOptics, AnExactEllipticMirrorReflectsThroughItsFocus) {
  Eigen::Matrix3d K;
  K << 540.0, 0.0, 511.5, 0.0, 540.0, 511.5, 0.0, 0.0, 1.0;
  const EllipticCamera camera(30.0, 20.0, K, Eigen::Matrix3d::Identity(), 19.0);
  const MirrorOptics optics(camera, SimTruth{});
  int scene = 0;
  for (int v = 0; v < kSide; v += 29) {
    for (int u = 0; u < kSide; u += 31) {
      Eigen::Vector3d origin, direction, bearing;
      if (optics.CastPixel(Eigen::Vector2d(u, v), &origin, &direction) != RayKind::kScene) continue;
      ASSERT_TRUE(camera.Bearing(Eigen::Vector2d(u, v), &bearing)) << u << ", " << v;
      EXPECT_LT((direction - bearing).norm(), kRayTolerance) << u << ", " << v;
      ++scene;
    }
  }
  EXPECT_GT(scene, 300);
}

TEST(NonCentralRenderer, AnExactTruthRendersTheCentralRenderersImage) {
  const auto camera = DefaultSimCamera();
  SceneRenderer central(camera, kSide, kSide, Room(), Options());
  NonCentralRenderer noncentral(*camera, SimTruth{}, kSide, kSide, Room(), Options());
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(250.0, -400.0, 30.0);
  std::vector<std::uint8_t> a(kSide * kSide), b(kSide * kSide);
  central.Render(R, t, a.data(), kSide, 0);
  noncentral.Render(R, t, b.data(), kSide, 0);
  // The same rays in float through another trace (per-pixel origins on the mirror, 3-4 cm from
  // F): texels agree except where a ray grazes a sharp edge and its rounding picks the
  // neighbour; the kinds agree except on the rim's and the disc's boundaries.
  int differ = 0, kind_differ = 0;
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      differ += std::abs(a[v * kSide + u] - b[v * kSide + u]) > 2;
      kind_differ += central.kind(u, v) != noncentral.kind(u, v);
    }
  }
  EXPECT_LT(differ, kSide * kSide / 200) << differ;  // < 0.5 %
  EXPECT_LT(kind_differ, 50) << kind_differ;
}

// Pixels a little inside and outside the rim's image, as the lens sees the rim directly: the
// boundary between housing and mirror is where the misplaced lens puts the rim.
void ExpectRimWhereTheLensSeesIt(const NonCentralRenderer& r) {
  const MirrorOptics& optics = r.optics();
  int checked = 0;
  for (int k = 0; k < 90; ++k) {
    const double phi = 2 * M_PI * k / 90;
    Eigen::Vector2d rim, centre;
    ASSERT_TRUE(optics.PixelOf(optics.MirrorPointAt(optics.rim_radius_mm(), phi), &rim));
    ASSERT_TRUE(optics.PixelOf(optics.MirrorPointAt(0.0, 0.0), &centre));
    const Eigen::Vector2d out = (rim - centre).normalized();
    const Eigen::Vector2d inside = rim - 1.5 * out, outside = rim + 1.5 * out;
    if (outside.minCoeff() < 0 || outside.maxCoeff() > kSide - 1) continue;
    EXPECT_EQ(r.kind(std::lround(inside.x()), std::lround(inside.y())), PixelKind::kScene) << k;
    EXPECT_EQ(r.kind(std::lround(outside.x()), std::lround(outside.y())), PixelKind::kHousing) << k;
    ++checked;
  }
  EXPECT_GT(checked, 40);
}

// The centroid of the disc's pixels and its area.
void Disc(const NonCentralRenderer& r, Eigen::Vector2d* centroid, int* area) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int n = 0;
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      if (r.kind(u, v) != PixelKind::kReflection) continue;
      sum += Eigen::Vector2d(u, v);
      ++n;
    }
  }
  *centroid = sum / std::max(n, 1);
  *area = n;
}

TEST(NonCentralRenderer, AMisplacedLensMovesTheRimAndTheCamerasReflection) {
  const Camera& camera = *DefaultSimCamera();
  NonCentralRenderer exact(camera, SimTruth{}, kSide, kSide, Room(), Options());
  const SimTruth truth = Misplaced({1.5, -1.0, 2.0}, {0.6, -0.4});
  NonCentralRenderer moved(camera, truth, kSide, kSide, Room(), Options());
  ExpectRimWhereTheLensSeesIt(exact);
  ExpectRimWhereTheLensSeesIt(moved);

  // The disc: an exact camera's is centred on the principal point; the moved camera's lies
  // where the lens sees the mirror point whose normal passes through the lens centre (its own
  // reflection's centre), found here by a brute search over the mirror.
  Eigen::Vector2d c0, c1;
  int area0, area1;
  Disc(exact, &c0, &area0);
  Disc(moved, &c1, &area1);
  EXPECT_LT((c0 - Eigen::Vector2d(511.5, 511.5)).norm(), 0.5);
  const MirrorOptics& optics = moved.optics();
  double best = 1e9;
  Eigen::Vector3d foot;
  for (double x = -6.0; x <= 6.0; x += 0.01) {
    for (double y = -6.0; y <= 6.0; y += 0.01) {
      const Eigen::Vector3d m = optics.MirrorPointAt(std::hypot(x, y), std::atan2(y, x));
      const double a = 28.1, b = 23.4, e = std::hypot(a, b);
      const Eigen::Vector3d n =
          Eigen::Vector3d(-m.x() / (b * b), -m.y() / (b * b), (m.z() + e) / (a * a)).normalized();
      const double miss = (optics.center() - m).cross(n).norm();
      if (miss < best) best = miss, foot = m;
    }
  }
  Eigen::Vector2d expected;
  ASSERT_TRUE(optics.PixelOf(foot, &expected));
  // The disc is not exactly symmetric about that point off the axis; a pixel allows for it.
  EXPECT_LT((c1 - expected).norm(), 1.0) << c1.transpose() << " vs " << expected.transpose();
  EXPECT_GT((c1 - c0).norm(), 10.0);
  // 2 mm towards the mirror: the camera's body is seen larger.
  EXPECT_GT(area1, area0);
}

TEST(NonCentralRenderer, ADistortedLensBendsTheRimAsTheDistortionSays) {
  const Camera& camera = *DefaultSimCamera();
  const RadTan barrel = {-0.12, 0.03, 0.0005, -0.0003};
  NonCentralRenderer r(camera, Misplaced({0, 0, 0}, {0, 0}, barrel), kSide, kSide, Room(),
                       Options());
  ExpectRimWhereTheLensSeesIt(r);
  // The rim's point on +x, worked by hand: x = 30 / 82.27 = 0.3647 (rim at z = 9.15 mm, the
  // lens 73.14 mm below F), r^2 = x^2, x_d = x (1 + k1 r^2 + k2 r^4) + p2 (r^2 + 2 x^2).
  const double x = 30.0 / (28.1 * std::sqrt(1.0 + 900.0 / (23.4 * 23.4)) - std::hypot(28.1, 23.4) +
                           2.0 * std::hypot(28.1, 23.4));
  const double r2 = x * x;
  const double x_d = x * (1.0 + barrel[0] * r2 + barrel[1] * r2 * r2) + barrel[3] * 3.0 * r2;
  Eigen::Vector2d rim;
  ASSERT_TRUE(r.optics().PixelOf(r.optics().MirrorPointAt(30.0, 0.0), &rim));
  EXPECT_NEAR(rim.x(), 511.5 + 1300.0 * x_d, 1e-9);
  EXPECT_LT(rim.x(), 511.5 + 1300.0 * x - 7.0);  // barrel: pulled in by 7.3 px
}

TEST(NonCentralRenderer, NoiseAndBrightnessFollowTheCentralRenderersRules) {
  const Camera& camera = *DefaultSimCamera();
  const SimTruth truth = Misplaced({0.5, 0, 0}, {0, 0});
  NonCentralRenderer quiet(camera, truth, kSide, kSide, Room(), Options());
  NonCentralRenderer noisy(camera, truth, kSide, kSide, Room(), Options(3.0));
  std::vector<std::uint8_t> a(kSide * kSide), b(kSide * kSide), c(kSide * kSide);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  quiet.Render(I, Eigen::Vector3d::Zero(), a.data(), kSide, 0);
  noisy.Render(I, Eigen::Vector3d::Zero(), b.data(), kSide, 0);
  noisy.Render(I, Eigen::Vector3d::Zero(), c.data(), kSide, 1);
  double sum = 0, sum2 = 0;
  int n = 0, same = 0;
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      const int k = v * kSide + u;
      if (quiet.kind(u, v) != PixelKind::kScene || a[k] < 20 || a[k] > 235) continue;
      const double d = b[k] - a[k];
      sum += d, sum2 += d * d, ++n;
      same += b[k] == c[k];
    }
  }
  EXPECT_NEAR(std::sqrt(sum2 / n - (sum / n) * (sum / n)), 3.0, 0.1);
  EXPECT_LT(same, n / 4);  // a fresh sample each frame
  std::vector<std::uint8_t> dim(kSide * kSide);
  quiet.Render(I, Eigen::Vector3d::Zero(), dim.data(), kSide, 0, 0.5);
  for (int k = 0; k < kSide * kSide; k += 997) {
    EXPECT_NEAR(dim[k], 0.5 * a[k], 1.0) << k;
  }
}

TEST(NonCentralRenderer, RejectsAModelWithoutAPerspectiveLens) {
  Eigen::Matrix3d K;
  K << 12.0, 0.0, 512.0, 0.0, 12.0, 512.0, 0.0, 0.0, 1.0;
  const ParabolicCamera parabolic(20.0, K, Eigen::Matrix3d::Identity(), 40.0);
  EXPECT_THROW(
      NonCentralRenderer(parabolic, Misplaced({1, 0, 0}, {0, 0}), kSide, kSide, Room(), Options()),
      std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar::capture
