// The world of sim://: its size, the ray/box intersection against hand-worked geometry, the
// texture's determinism per seed, the checkerboards where the scene says they are, and the
// richness of the texture that feature matching needs.
#include "capture/sim/scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

namespace omnipolar::capture {
namespace {

constexpr double kGeometryTolMm = 1e-9;  // double arithmetic on metre-sized boxes

const Scene& Room() {
  static const Scene scene(SceneKind::kRoom, 0);
  return scene;
}

TEST(Scene, RoomAndCorridorHaveLabSizesWithTheCameraOriginAboveTheFloor) {
  const Scene::Bounds room = Scene::BoundsOf(SceneKind::kRoom);
  EXPECT_EQ(room.max_mm - room.min_mm, Eigen::Vector3d(8000, 6000, 3000));
  const Scene::Bounds corridor = Scene::BoundsOf(SceneKind::kCorridor);
  EXPECT_EQ(corridor.max_mm - corridor.min_mm, Eigen::Vector3d(20000, 2400, 2700));
  for (const Scene::Bounds& box : {room, corridor}) {
    EXPECT_DOUBLE_EQ(box.min_mm.z(), -1200.0) << "the default camera stands 1.2 m above the floor";
    EXPECT_TRUE(box.Contains(Eigen::Vector3d::Zero()));
    EXPECT_FALSE(box.Contains(box.max_mm));  // strictly inside only
  }
  EXPECT_EQ(Room().min_mm(), room.min_mm);
  EXPECT_EQ(Room().max_mm(), room.max_mm);
}

TEST(Scene, IntersectHitsTheFacesWorkedOutByHand) {
  const Scene& s = Room();
  struct Case {
    Eigen::Vector3d d;
    Face face;
    Eigen::Vector3d point;
    double distance;
  };
  const Case cases[] = {
      {{0, 0, -1}, Face::kFloor, {0, 0, -1200}, 1200},
      {{0, 0, 2}, Face::kCeiling, {0, 0, 1800}, 1800},
      {{1, 0, 0}, Face::kXMax, {4700, 0, 0}, 4700},
      {{-1, 0, 0}, Face::kXMin, {-3300, 0, 0}, 3300},
      {{0, -1, 0}, Face::kYMin, {0, -2600, 0}, 2600},
      // Diagonal in the floor plane: y = 3400 comes before x = 4700.
      {{1, 1, 0}, Face::kYMax, {3400, 3400, 0}, 3400 * std::sqrt(2.0)},
      // Down at 45 deg towards +x: the floor (1.2 m) before the wall (4.7 m).
      {{1, 0, -1}, Face::kFloor, {1200, 0, -1200}, 1200 * std::sqrt(2.0)},
  };
  for (const Case& c : cases) {
    Scene::Hit hit;
    ASSERT_TRUE(s.Intersect(Eigen::Vector3d::Zero(), c.d, &hit)) << c.d.transpose();
    EXPECT_EQ(hit.face, c.face) << c.d.transpose();
    EXPECT_LT((hit.point_mm - c.point).norm(), 1e-6) << c.d.transpose();
    EXPECT_NEAR(hit.distance_mm, c.distance, 1e-6) << c.d.transpose();
  }
}

TEST(Scene, IntersectReturnsThePointOnTheRayAndOnTheBoxFromAnyInsideOrigin) {
  const Scene& s = Room();
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> gauss;
  for (int k = 0; k < 2000; ++k) {
    Eigen::Vector3d o;
    for (int a = 0; a < 3; ++a)
      o[a] = s.min_mm()[a] + (0.01 + 0.98 * unit(rng)) * (s.max_mm()[a] - s.min_mm()[a]);
    const Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    Scene::Hit hit;
    ASSERT_TRUE(s.Intersect(o, d, &hit));
    const int n = NormalAxis(hit.face);
    const double plane = static_cast<int>(hit.face) % 2 ? s.max_mm()[n] : s.min_mm()[n];
    EXPECT_EQ(hit.point_mm[n], plane);
    // On the ray, forwards, and inside the closed box (no face crossed earlier).
    EXPECT_GT(hit.distance_mm, 0.0);
    EXPECT_LT((o + hit.distance_mm * d.normalized() - hit.point_mm).norm(), 1e-6);
    EXPECT_TRUE(((hit.point_mm - s.min_mm()).array() >= -kGeometryTolMm).all() &&
                ((s.max_mm() - hit.point_mm).array() >= -kGeometryTolMm).all())
        << hit.point_mm.transpose();
    EXPECT_EQ(hit.ab_mm,
              Eigen::Vector2d(hit.point_mm[AxisA(hit.face)], hit.point_mm[AxisB(hit.face)]));
  }
}

TEST(Scene, IntersectRefusesAnOriginOutsideAndADegenerateDirection) {
  Scene::Hit hit;
  EXPECT_FALSE(Room().Intersect({5000, 0, 0}, {-1, 0, 0}, &hit));
  EXPECT_FALSE(Room().Intersect({0, 0, 0}, {0, 0, 0}, &hit));
  EXPECT_FALSE(Room().Intersect({0, 0, 0}, {NAN, 0, 1}, &hit));
}

TEST(Scene, TheSameSeedBuildsTheSameWorldAndAnotherSeedAnotherTexture) {
  const Scene again(SceneKind::kRoom, 0);
  const Scene other(SceneKind::kRoom, 1);
  for (int f = 0; f < kNumFaces; ++f) {
    const auto& a = Room().texture(static_cast<Face>(f)).texels;
    EXPECT_EQ(a, again.texture(static_cast<Face>(f)).texels) << "face " << f;
    const auto& b = other.texture(static_cast<Face>(f)).texels;
    ASSERT_EQ(a.size(), b.size());
    std::size_t differ = 0;
    for (std::size_t k = 0; k < a.size(); ++k) differ += std::abs(a[k] - b[k]) > 3;
    EXPECT_GT(differ, a.size() / 2) << "face " << f << ": the seed must change the texture";
  }
  // The boards are ground truth: fixed per kind, whatever the seed.
  ASSERT_EQ(Room().boards().size(), other.boards().size());
  for (std::size_t k = 0; k < Room().boards().size(); ++k) {
    EXPECT_EQ(Room().boards()[k].origin_ab_mm, other.boards()[k].origin_ab_mm);
  }
}

TEST(Scene, CheckerboardsArePaintedWhereTheSceneSaysWithAWhiteMargin) {
  for (SceneKind kind : {SceneKind::kRoom, SceneKind::kCorridor}) {
    const Scene scene(kind, 3);
    ASSERT_GE(scene.boards().size(), 6u);
    bool on_floor = false;
    for (const Checkerboard& b : scene.boards()) {
      on_floor |= b.face == Face::kFloor;
      const double s = b.square_mm;
      for (int i = -1; i <= b.squares_a; ++i) {
        for (int j = -1; j <= b.squares_b; ++j) {
          const double a = b.origin_ab_mm.x() + (i + 0.5) * s,
                       bb = b.origin_ab_mm.y() + (j + 0.5) * s;
          const bool margin = i < 0 || j < 0 || i == b.squares_a || j == b.squares_b;
          const bool dark = !margin && (i + j) % 2 == 0;
          EXPECT_EQ(scene.Sample(b.face, a, bb), dark ? Scene::kDarkSquare : Scene::kBrightSquare)
              << "face " << static_cast<int>(b.face) << " square " << i << ", " << j;
        }
      }
      // A corner is where it says: a point of the face's plane at the board's coordinates.
      const Eigen::Vector3d c = scene.BoardCorner(b, 1, 2);
      const int n = NormalAxis(b.face);
      EXPECT_EQ(c[n], static_cast<int>(b.face) % 2 ? scene.max_mm()[n] : scene.min_mm()[n]);
      EXPECT_EQ(c[AxisA(b.face)], b.origin_ab_mm.x() + s);
      EXPECT_EQ(c[AxisB(b.face)], b.origin_ab_mm.y() + 2 * s);
    }
    EXPECT_TRUE(on_floor);
  }
}

TEST(Scene, SampleInterpolatesBilinearlyBetweenTexelCentres) {
  const Face face = Face::kXMax;
  const FaceTexture& t = Room().texture(face);
  const int i = 123, j = 45;
  auto texel = [&](int di, int dj) {
    return static_cast<float>(t.texels[static_cast<std::size_t>(j + dj) * t.width + i + di]);
  };
  const double a = t.min_ab_mm.x() + (i + 0.5) * Scene::kTexelMm;
  const double b = t.min_ab_mm.y() + (j + 0.5) * Scene::kTexelMm;
  EXPECT_FLOAT_EQ(Room().Sample(face, a, b), texel(0, 0));
  EXPECT_NEAR(Room().Sample(face, a + 0.5 * Scene::kTexelMm, b), 0.5f * (texel(0, 0) + texel(1, 0)),
              1e-4);
  EXPECT_NEAR(Room().Sample(face, a + 0.5 * Scene::kTexelMm, b + 0.5 * Scene::kTexelMm),
              0.25f * (texel(0, 0) + texel(1, 0) + texel(0, 1) + texel(1, 1)), 1e-4);
}

// Feature matching needs texture everywhere at the scale of a few pixels: in 10 cm patches
// (about 15 x 15 pixels on the walls at 3 m) the grey levels must vary.
TEST(Scene, TextureVariesInAlmostEveryTenCentimetrePatchOfEveryFace) {
  constexpr int kPatch = 20;                // texels: 10 cm
  constexpr double kMinPatchStdGrey = 6.0;  // a few times the default sensor noise (2)
  constexpr double kMinRichFraction = 0.9;
  for (int f = 0; f < kNumFaces; ++f) {
    const FaceTexture& t = Room().texture(static_cast<Face>(f));
    int patches = 0, rich = 0;
    for (int pj = 0; pj + kPatch <= t.height; pj += kPatch) {
      for (int pi = 0; pi + kPatch <= t.width; pi += kPatch) {
        double sum = 0.0, sum2 = 0.0;
        for (int j = pj; j < pj + kPatch; ++j) {
          for (int i = pi; i < pi + kPatch; ++i) {
            const double v = t.texels[static_cast<std::size_t>(j) * t.width + i];
            sum += v;
            sum2 += v * v;
          }
        }
        const double n = kPatch * kPatch;
        const double var = sum2 / n - (sum / n) * (sum / n);
        ++patches;
        rich += std::sqrt(std::max(0.0, var)) >= kMinPatchStdGrey;
      }
    }
    EXPECT_GE(static_cast<double>(rich) / patches, kMinRichFraction)
        << "face " << f << ": " << rich << " of " << patches << " patches vary";
  }
}

}  // namespace
}  // namespace omnipolar::capture
