// The renderer against the geometry core: a world point's image lands at the pixel
// Camera::Project predicts (checker squares, and their edges to a fraction of a pixel), the rim
// and the camera's reflection are where the model puts them, the noise has the requested
// statistics, and the output is deterministic — for every camera model.
#include "capture/sim/scene_renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <ostream>
#include <vector>

#include "capture/sim/sim_backend.h"

namespace omnipolar {
// So that ctest and gtest name the parameter, not its bytes.
void PrintTo(ModelId id, std::ostream* out) {
  *out << VisitModel(id, [](auto model) { return decltype(model)::kName; });
}
}  // namespace omnipolar

namespace omnipolar::capture {
namespace {

constexpr int kSide = 1024;
using Image = std::vector<std::uint8_t>;

Eigen::Matrix3d RotationAbout(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

// One camera a model, all made for 1024 x 1024, with skew, non-square pixels and a tilted lens
// where the model allows, so that nothing passes only for the ideal case.
std::shared_ptr<const Camera> TestCamera(ModelId id) {
  Eigen::Matrix3d K;
  switch (id) {
    case ModelId::kHyperbolic:
      K << 1300.0, 0.8, 512.3, 0.0, 1290.0, 509.6, 0.0, 0.0, 1.0;
      return std::make_shared<HyperbolicCamera>(28.1, 23.4, K, RotationAbout({1, 0.3, 0}, 0.01),
                                                30.0);
    case ModelId::kElliptic:
      K << 540.0, 0.3, 511.2, 0.0, 536.0, 513.9, 0.0, 0.0, 1.0;
      return std::make_shared<EllipticCamera>(30.0, 20.0, K, RotationAbout({0.2, 1, 0}, 0.008));
    case ModelId::kParabolic:
      K << 12.0, 0.01, 512.0, 0.0, 12.1, 510.0, 0.0, 0.0, 1.0;
      return std::make_shared<ParabolicCamera>(20.0, K, RotationAbout({0, 0, 1}, 0.17), 40.0);
    case ModelId::kUnified:
      break;
  }
  K << 300.0, 0.2, 512.0, 0.0, 301.0, 510.0, 0.0, 0.0, 1.0;
  return std::make_shared<UnifiedCamera>(0.9, K);
}

std::shared_ptr<const Scene> Room() {
  static const auto scene = std::make_shared<const Scene>(SceneKind::kRoom, 0);
  return scene;
}

SceneRendererOptions Options(double noise = 0.0, int threads = 2) {
  SceneRendererOptions o;
  o.noise_grey_levels = noise;
  o.threads = threads;
  return o;
}

Image Render(SceneRenderer& r, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
             std::uint64_t frame = 0, double brightness = 1.0) {
  Image image(static_cast<std::size_t>(r.width()) * r.height());
  r.Render(R, t, image.data(), r.width(), frame, brightness);
  return image;
}

std::uint8_t At(const Image& image, int u, int v) {
  return image[static_cast<std::size_t>(v) * kSide + u];
}

double Bilinear(const Image& image, const Eigen::Vector2d& u) {
  const int i = static_cast<int>(std::floor(u.x())), j = static_cast<int>(std::floor(u.y()));
  const double a = u.x() - i, b = u.y() - j;
  return (1 - b) * ((1 - a) * At(image, i, j) + a * At(image, i + 1, j)) +
         b * ((1 - a) * At(image, i, j + 1) + a * At(image, i + 1, j + 1));
}

// The pixel of a world point seen from pose (R, t): X_camera = R (X_world - t); none when it
// is not imaged or too near the image border for a neighbourhood.
std::optional<Eigen::Vector2d> PixelOf(const Camera& cam, const Eigen::Matrix3d& R,
                                       const Eigen::Vector3d& t, const Eigen::Vector3d& X) {
  Eigen::Vector2d u;
  if (!cam.Project(R * (X - t), &u)) return std::nullopt;
  if (!(u.x() >= 3 && u.y() >= 3 && u.x() <= kSide - 4 && u.y() <= kSide - 4)) return std::nullopt;
  return u;
}

bool SceneAround(const SceneRenderer& r, const Eigen::Vector2d& u, int radius) {
  const int ci = static_cast<int>(std::lround(u.x())), cj = static_cast<int>(std::lround(u.y()));
  for (int j = cj - radius; j <= cj + radius; ++j) {
    for (int i = ci - radius; i <= ci + radius; ++i) {
      if (r.kind(i, j) != PixelKind::kScene) return false;
    }
  }
  return true;
}

struct SquareCheck {
  int checked = 0;
  int wrong = 0;
};

// Every checker square whose image is big enough: the pixel at the projection of its centre
// must have the square's colour. `to_camera` maps a world point to the camera frame.
template <typename ToCamera>
SquareCheck CheckSquares(const SceneRenderer& r, const Image& image, ToCamera&& to_camera) {
  constexpr double kMinHalfSquarePx = 2.5;  // the centre pixel then lies well inside the square
  constexpr int kDarkBelow = 60, kBrightAbove = 200;
  const Scene& scene = r.scene();
  SquareCheck result;
  for (const Checkerboard& b : scene.boards()) {
    for (int i = 0; i < b.squares_a; ++i) {
      for (int j = 0; j < b.squares_b; ++j) {
        const double s = b.square_mm;
        const double a = b.origin_ab_mm.x() + (i + 0.5) * s,
                     bb = b.origin_ab_mm.y() + (j + 0.5) * s;
        Eigen::Vector2d u;
        if (!r.camera().Project(to_camera(scene.WorldPoint(b.face, a, bb)), &u)) continue;
        if (!(u.x() >= 3 && u.y() >= 3 && u.x() <= kSide - 4 && u.y() <= kSide - 4)) continue;
        bool big = true;
        for (const auto& [da, db] : {std::pair{0.5, 0.0}, {-0.5, 0.0}, {0.0, 0.5}, {0.0, -0.5}}) {
          Eigen::Vector2d edge;
          big = big &&
                r.camera().Project(to_camera(scene.WorldPoint(b.face, a + da * s, bb + db * s)),
                                   &edge) &&
                (edge - u).norm() >= kMinHalfSquarePx;
        }
        if (!big || !SceneAround(r, u, 1)) continue;
        const int value =
            At(image, static_cast<int>(std::lround(u.x())), static_cast<int>(std::lround(u.y())));
        const bool dark = (i + j) % 2 == 0;
        ++result.checked;
        result.wrong += dark ? value >= kDarkBelow : value <= kBrightAbove;
      }
    }
  }
  return result;
}

class EveryModel : public ::testing::TestWithParam<ModelId> {
 protected:
  static const Eigen::Matrix3d& PoseR() {
    static const Eigen::Matrix3d R = RotationAbout({0.3, -0.2, 1.0}, 0.5);
    return R;
  }
  static const Eigen::Vector3d& PoseT() {
    static const Eigen::Vector3d t(350.0, -420.0, 150.0);
    return t;
  }
};

TEST_P(EveryModel, CheckerSquaresLandWhereProjectPutsThemAndAWrongPoseConventionIsCaught) {
  SceneRenderer r(TestCamera(GetParam()), kSide, kSide, Room(), Options());
  const Eigen::Matrix3d& R = PoseR();
  const Eigen::Vector3d& t = PoseT();
  const Image image = Render(r, R, t);
  const SquareCheck right = CheckSquares(
      r, image, [&](const Eigen::Vector3d& X) -> Eigen::Vector3d { return R * (X - t); });
  EXPECT_GE(right.checked, 80) << "too few squares imaged large enough to test";
  EXPECT_EQ(right.wrong, 0) << "of " << right.checked << " squares";
  // The check has teeth: with the transposed rotation most squares are wrong.
  const SquareCheck transposed = CheckSquares(
      r, image,
      [&](const Eigen::Vector3d& X) -> Eigen::Vector3d { return R.transpose() * (X - t); });
  EXPECT_GT(transposed.wrong, transposed.checked / 2) << "of " << transposed.checked << " squares";
}

TEST_P(EveryModel, RimHousingAndSceneAreWhereTheModelPutsThem) {
  const auto cam = TestCamera(GetParam());
  SceneRenderer r(cam, kSide, kSide, Room(), Options());
  const Image image = Render(r, PoseR(), PoseT());
  // Scene pixels carry texture; housing pixels are exactly the housing level (no noise here).
  double sum = 0.0, sum2 = 0.0;
  std::size_t scene = 0;
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      const std::uint8_t value = At(image, u, v);
      switch (r.kind(u, v)) {
        case PixelKind::kHousing:
          ASSERT_EQ(value, SceneRenderer::kHousingLevel);
          break;
        case PixelKind::kReflection:
          ASSERT_EQ(value, SceneRenderer::kReflectionLevel);
          break;
        case PixelKind::kScene:
          ++scene;
          sum += value;
          sum2 += static_cast<double>(value) * value;
      }
    }
  }
  EXPECT_EQ(scene, r.scene_pixel_count());
  EXPECT_GT(scene, 300000u) << "the mirror should fill most of the image";
  const double mean = sum / scene;
  EXPECT_GT(std::sqrt(sum2 / scene - mean * mean), 25.0) << "scene pixels must be textured";

  // The rim: pixels more than 2 px outside RimPixels are housing, more than 2 px inside are not.
  const RowMatrixX2d rim = cam->RimPixels(1440);
  if (rim.rows() == 0) return;  // the sphere model has no rim
  const Eigen::Vector2d centre = rim.colwise().mean().transpose();
  std::vector<std::pair<double, double>> polar;  // angle about the centre -> radius
  for (Eigen::Index k = 0; k < rim.rows(); ++k) {
    const Eigen::Vector2d d = rim.row(k).transpose() - centre;
    polar.push_back({std::atan2(d.y(), d.x()), d.norm()});
  }
  std::sort(polar.begin(), polar.end());
  auto rim_radius = [&](double angle) {
    auto hi = std::lower_bound(polar.begin(), polar.end(), std::pair{angle, 0.0});
    if (hi == polar.end() || hi == polar.begin())
      return std::min(polar.front().second, polar.back().second);
    const auto lo = hi - 1;
    const double w = (angle - lo->first) / (hi->first - lo->first);
    return lo->second + w * (hi->second - lo->second);
  };
  int outside = 0, inside = 0;
  for (int v = 0; v < kSide; v += 3) {
    for (int u = 0; u < kSide; u += 3) {
      const Eigen::Vector2d d = Eigen::Vector2d(u, v) - centre;
      const double margin = d.norm() - rim_radius(std::atan2(d.y(), d.x()));
      if (margin > 2.0) {
        ++outside;
        ASSERT_EQ(r.kind(u, v), PixelKind::kHousing) << u << ", " << v;
      } else if (margin < -2.0) {
        ++inside;
        ASSERT_NE(r.kind(u, v), PixelKind::kHousing) << u << ", " << v;
      }
    }
  }
  EXPECT_GT(outside, 1000);
  EXPECT_GT(inside, 30000);
}

TEST_P(EveryModel, TheCamerasReflectionIsADiscOfTwelveDegreesAboutTheImageOfTheAxis) {
  const auto cam = TestCamera(GetParam());
  SceneRenderer r(cam, kSide, kSide, Room(), Options());
  const Eigen::Vector3d axis = r.axis_bearing();
  ASSERT_NEAR(axis.norm(), 1.0, 1e-9);
  // The bearing at the image of the axis points at the camera: -z for the mirrors, +z for the
  // sphere model (whose image centre looks along its axis).
  EXPECT_NEAR(std::abs(axis.z()), 1.0, 1e-3);
  const Eigen::Vector3d e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
  for (int k = 0; k < 16; ++k) {
    const double phi = 2 * M_PI * k / 16;
    for (const auto& [angle_deg, kind] :
         {std::pair{11.0, PixelKind::kReflection}, {13.0, PixelKind::kScene}}) {
      const double a = angle_deg * M_PI / 180;
      const Eigen::Vector3d d =
          std::cos(a) * axis + std::sin(a) * (std::cos(phi) * e1 + std::sin(phi) * e2);
      Eigen::Vector2d u;
      // Project takes scene points; for the elliptic mirror the point seen along bearing d is
      // still at +d (the bearing already points towards the scene).
      ASSERT_TRUE(cam->Project(1000.0 * d, &u)) << angle_deg << " deg, azimuth " << phi;
      EXPECT_EQ(r.kind(static_cast<int>(std::lround(u.x())), static_cast<int>(std::lround(u.y()))),
                kind)
          << angle_deg << " deg at azimuth " << phi << " rad, pixel " << u.transpose();
    }
  }
}

TEST_P(EveryModel, NoiseFreeRendersAreIdenticalForOnePoseAndThreadCountAndDifferForAnother) {
  const auto cam = TestCamera(GetParam());
  SceneRenderer two(cam, kSide, kSide, Room(), Options(0.0, 2));
  SceneRenderer one(cam, kSide, kSide, Room(), Options(0.0, 1));
  const Image a = Render(two, PoseR(), PoseT(), 0);
  EXPECT_EQ(a, Render(two, PoseR(), PoseT(), 7)) << "no noise: the frame index must not matter";
  EXPECT_EQ(a, Render(one, PoseR(), PoseT(), 0)) << "the thread count must not matter";
  // 30 cm along x and 10 deg about the vertical: a clearly different image.
  const Image b =
      Render(two, RotationAbout({0, 0, 1}, 0.17) * PoseR(), PoseT() + Eigen::Vector3d(300, 0, 0));
  double diff = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) diff += std::abs(a[k] - b[k]);
  EXPECT_GT(diff / two.scene_pixel_count(), 10.0) << "mean grey-level change per scene pixel";
}

// Each instruction set's build of the kernel gives the same bytes: every level this CPU runs
// (AVX2 and AVX-512 on x86 where present; on aarch64 the baseline is the AdvSIMD build) against
// the portable baseline, for two camera models and with noise.
TEST(SceneRenderer, EverySimdLevelRendersTheSameBytes) {
  const Eigen::Matrix3d R = RotationAbout({0.3, -0.2, 1.0}, 0.5);
  const Eigen::Vector3d t(350.0, -420.0, 150.0);
  for (ModelId model : {ModelId::kHyperbolic, ModelId::kParabolic}) {
    SceneRendererOptions o = Options(2.0);
    o.simd = SimdLevel::kBaseline;
    SceneRenderer baseline(TestCamera(model), kSide, kSide, Room(), o);
    EXPECT_EQ(baseline.simd(), SimdLevel::kBaseline);
    const Image expected = Render(baseline, R, t, 3);
    for (SimdLevel level : SupportedSimdLevels()) {
      o.simd = level;
      SceneRenderer r(TestCamera(model), kSide, kSide, Room(), o);
      // kNeon has no build of its own here: it runs the baseline's.
      EXPECT_EQ(r.simd(), level == SimdLevel::kNeon ? SimdLevel::kBaseline : level);
      EXPECT_EQ(Render(r, R, t, 3), expected) << "SIMD level " << SimdLevelName(level);
    }
  }
}

// kAuto takes the widest build within OMNIPOLAR_SIMD (ctest runs the renderer's tests once more
// with it set to baseline); a level the CPU lacks is refused.
TEST(SceneRenderer, AutoObeysTheSimdCeilingAndAMissingLevelIsAnError) {
  SceneRendererOptions o = Options(0.0);
  SceneRenderer r(TestCamera(ModelId::kHyperbolic), 16, 16, Room(), o);
  const SimdLevel ceiling = SimdCeiling();
  if (ceiling == SimdLevel::kBaseline) {
    EXPECT_EQ(r.simd(), SimdLevel::kBaseline);
  }
  if (ceiling == SimdLevel::kAuto) {
    const SimdLevel widest = SupportedSimdLevels().back();
    EXPECT_EQ(r.simd(), widest == SimdLevel::kNeon ? SimdLevel::kBaseline : widest);
  }
  for (SimdLevel level : {SimdLevel::kAvx2, SimdLevel::kAvx512, SimdLevel::kNeon}) {
    if (CpuSupports(level)) continue;
    o.simd = level;
    EXPECT_THROW(SceneRenderer(TestCamera(ModelId::kHyperbolic), 16, 16, Room(), o),
                 std::invalid_argument)
        << SimdLevelName(level);
  }
}

// To a fraction of a pixel: along a line across a checker edge, the rendered image crosses the
// grey level half-way between dark and bright where Project puts the edge.
TEST(SceneRenderer, CheckerEdgesLieWithinAFractionOfAPixelOfTheirProjection) {
  // One ray a pixel, no antialiasing: where a texel (5 mm) is smaller than a pixel (the floor
  // near the image centre: ~15 mm a pixel) the rendered edge is a step between two pixels and
  // its position is only known to half a pixel. Where texels are about a pixel (the walls)
  // the bilinear ramp puts it to a few tenths. A convention slip (a half-pixel shift, a pose
  // error) would show as a bias: the mean error vector over edges of all orientations.
  constexpr double kMeanTolPx = 0.15;
  constexpr double kMaxTolPx = 0.6;
  constexpr double kWallMaxTolPx = 0.35;
  constexpr double kBiasTolPx = 0.05;
  constexpr double kMinEdgeSpanPx = 4.0;  // half a square on each side of the edge, at least
  const auto cam = DefaultSimCamera();
  SceneRenderer r(cam, kSide, kSide, Room(), Options());
  const Eigen::Matrix3d R = RotationAbout({0.1, 0.2, 1.0}, 0.3);
  const Eigen::Vector3d t(-200.0, 250.0, 80.0);
  const Image image = Render(r, R, t);
  const double mid = 0.5 * (Scene::kDarkSquare + Scene::kBrightSquare);
  const Scene& scene = r.scene();
  double sum = 0.0, worst = 0.0, wall_worst = 0.0;
  int edges = 0;
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  for (const Checkerboard& b : scene.boards()) {
    const double s = b.square_mm;
    // Edges across a (between squares i - 1 and i, at the middle of row j) and across b.
    for (int dir = 0; dir < 2; ++dir) {
      const int n_cross = dir == 0 ? b.squares_a : b.squares_b;
      const int n_along = dir == 0 ? b.squares_b : b.squares_a;
      for (int i = 1; i < n_cross; ++i) {
        for (int j = 0; j < n_along; ++j) {
          // World point at offset x (mm) across the edge.
          auto point = [&](double x) {
            const double cross = (dir == 0 ? b.origin_ab_mm.x() : b.origin_ab_mm.y()) + i * s + x;
            const double along =
                (dir == 0 ? b.origin_ab_mm.y() : b.origin_ab_mm.x()) + (j + 0.5) * s;
            return dir == 0 ? scene.WorldPoint(b.face, cross, along)
                            : scene.WorldPoint(b.face, along, cross);
          };
          const auto edge = PixelOf(*cam, R, t, point(0.0));
          const auto before = PixelOf(*cam, R, t, point(-0.5 * s));
          const auto after = PixelOf(*cam, R, t, point(0.5 * s));
          if (!edge || !before || !after) continue;
          if ((*before - *edge).norm() < kMinEdgeSpanPx || (*after - *edge).norm() < kMinEdgeSpanPx)
            continue;
          if (!SceneAround(r, *before, 2) || !SceneAround(r, *after, 2) ||
              !SceneAround(r, *edge, 2))
            continue;
          // Walk across in small steps; the crossing of `mid`, linearly interpolated.
          constexpr int kSteps = 400;
          std::optional<double> crossing;
          double prev_x = -0.5 * s, prev = Bilinear(image, *before) - mid;
          for (int k = 1; k <= kSteps && !crossing; ++k) {
            const double x = -0.5 * s + s * k / kSteps;
            const auto u = PixelOf(*cam, R, t, point(x));
            if (!u) break;
            const double value = Bilinear(image, *u) - mid;
            if ((prev < 0) != (value < 0)) crossing = prev_x + (x - prev_x) * prev / (prev - value);
            prev_x = x;
            prev = value;
          }
          ASSERT_TRUE(crossing.has_value())
              << "no edge found on board face " << static_cast<int>(b.face);
          const Eigen::Vector2d error = *PixelOf(*cam, R, t, point(*crossing)) - *edge;
          const double error_px = error.norm();
          bias += error;
          if (b.face != Face::kFloor) wall_worst = std::max(wall_worst, error_px);
          sum += error_px;
          worst = std::max(worst, error_px);
          ++edges;
        }
      }
    }
  }
  ASSERT_GE(edges, 100);
  bias /= edges;
  std::printf(
      "checker edges: %d, mean error %.3f px, worst %.3f px (walls %.3f), bias (%.3f, %.3f) px\n",
      edges, sum / edges, worst, wall_worst, bias.x(), bias.y());
  EXPECT_LT(sum / edges, kMeanTolPx);
  EXPECT_LT(worst, kMaxTolPx);
  EXPECT_LT(wall_worst, kWallMaxTolPx);
  EXPECT_LT(bias.cwiseAbs().maxCoeff(), kBiasTolPx);
}

TEST(SceneRenderer, NoiseHasTheRequestedStdIsFreshEachFrameAndRepeatsForAFrameIndex) {
  constexpr double kSigma = 3.0;
  const auto cam = DefaultSimCamera();
  SceneRenderer clean(cam, kSide, kSide, Room(), Options(0.0));
  SceneRenderer noisy(cam, kSide, kSide, Room(), Options(kSigma));
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d t = Eigen::Vector3d::Zero();
  const Image base = Render(clean, R, t);
  const Image n0 = Render(noisy, R, t, 0), n1 = Render(noisy, R, t, 1);
  EXPECT_EQ(n0, Render(noisy, R, t, 0)) << "the noise is a function of the frame index";
  double sum = 0.0, sum2 = 0.0, cross = 0.0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < base.size(); ++k) {
    // Away from 0 and 255, where clipping would bias the statistics.
    if (base[k] < 20 || base[k] > 235) continue;
    const double e0 = n0[k] - base[k], e1 = n1[k] - base[k];
    sum += e0;
    sum2 += e0 * e0;
    cross += e0 * e1;
    ++count;
  }
  ASSERT_GT(count, 200000u);
  const double mean = sum / count, std = std::sqrt(sum2 / count - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.05);
  // Rounding the Gaussian to integers adds 1/12 to the variance.
  EXPECT_NEAR(std, std::sqrt(kSigma * kSigma + 1.0 / 12.0), 0.1);
  EXPECT_LT(std::abs(cross / count) / (std * std), 0.02)
      << "frames 0 and 1 must have independent noise";
}

TEST(SceneRenderer, BrightnessScalesEveryPixel) {
  SceneRenderer r(DefaultSimCamera(), kSide, kSide, Room(), Options());
  const Image full = Render(r, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 0, 1.0);
  const Image half = Render(r, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 0, 0.5);
  const Image triple = Render(r, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 0, 3.0);
  std::size_t saturated = 0;
  for (std::size_t k = 0; k < full.size(); ++k) {
    ASSERT_LE(std::abs(half[k] - 0.5 * full[k]), 1.0) << k;
    ASSERT_LE(std::abs(triple[k] - std::min(255.0, 3.0 * full[k])), 2.0) << k;
    saturated += triple[k] == 255;
  }
  EXPECT_GT(saturated, 100000u) << "3x brightness saturates the bright walls";
}

TEST(SceneRenderer, ACentreOutsideTheRoomIsMovedJustInside) {
  SceneRenderer r(DefaultSimCamera(), 256, 256, Room(), Options());
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  EXPECT_EQ(Render(r, R, {9000.0, 0.0, 0.0}), Render(r, R, {Room()->max_mm().x() - 1.0, 0.0, 0.0}));
}

TEST(SceneRenderer, TheCorridorIsAnotherWorld) {
  SceneRenderer room(DefaultSimCamera(), kSide, kSide, Room(), Options());
  SceneRenderer corridor(DefaultSimCamera(), kSide, kSide,
                         std::make_shared<const Scene>(SceneKind::kCorridor, 0), Options());
  const Image a = Render(room, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const Image b = Render(corridor, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  double diff = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) diff += std::abs(a[k] - b[k]);
  EXPECT_GT(diff / room.scene_pixel_count(), 20.0);
}

TEST(SceneRenderer, RejectsBadArguments) {
  EXPECT_THROW(SceneRenderer(nullptr, 16, 16, Room()), std::invalid_argument);
  EXPECT_THROW(SceneRenderer(DefaultSimCamera(), 16, 16, nullptr), std::invalid_argument);
  EXPECT_THROW(SceneRenderer(DefaultSimCamera(), 0, 16, Room()), std::invalid_argument);
  EXPECT_THROW(SceneRenderer(DefaultSimCamera(), 16, 16, Room(), Options(60.0)),
               std::invalid_argument);
  SceneRendererOptions o;
  o.reflection_half_angle_rad = 2.0;
  EXPECT_THROW(SceneRenderer(DefaultSimCamera(), 16, 16, Room(), o), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Sim, EveryModel,
                         ::testing::Values(ModelId::kHyperbolic, ModelId::kElliptic,
                                           ModelId::kParabolic, ModelId::kUnified),
                         [](const auto& info) {
                           switch (info.param) {
                             case ModelId::kHyperbolic:
                               return "Hyperbolic";
                             case ModelId::kElliptic:
                               return "Elliptic";
                             case ModelId::kParabolic:
                               return "Parabolic";
                             case ModelId::kUnified:
                               break;
                           }
                           return "Unified";
                         });

}  // namespace
}  // namespace omnipolar::capture
