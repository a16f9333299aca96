// The alignment's model of a misplaced camera (a Newton inversion) against the sim's optics of
// the same camera (a forward ray cast, capture/sim/mirror_optics.h), written apart: a pixel's
// ray, cast and reflected by the sim, must project back to that pixel through the model, for
// points near and far and for the camera body's outline; and the rim and the reflection's edge
// must be where the sim's rendered kinds change.
#include "calib/alignment_model.h"

#include <gtest/gtest.h>

#include <cmath>

#include "capture/sim/mirror_optics.h"
#include "capture/sim/noncentral_renderer.h"
#include "capture/sim/sim_backend.h"

namespace omnipolar {
namespace {

constexpr double kDeg = M_PI / 180.0;
// Both sides solve exactly (Newton to 1e-12 mm on the mirror): rounding and the model's
// Newton tolerance only.
constexpr double kRoundTripPx = 1e-6;

struct Case {
  Eigen::Vector3d offset_mm;
  Eigen::Vector2d tilt_deg;
  RadTan distortion;
};

const Case kCases[] = {
    {{0, 0, 0}, {0, 0}, {}},
    {{1.5, -0.8, 2.5}, {0.7, -0.4}, {}},
    {{-2.0, 2.0, -3.0}, {-1.0, 1.0}, {}},
    {{0.4, 0.3, -1.0}, {0.2, 0.5}, {-0.1, 0.02, 0.0008, -0.0005}},
};

capture::SimTruth Truth(const Case& c) {
  capture::SimTruth t;
  t.offset_mm = c.offset_mm;
  t.tilt_rad = c.tilt_deg * kDeg;
  t.distortion = c.distortion;
  return t;
}

Misplacement ModelOf(const Case& c) {
  Misplacement m;
  m.offset_mm = c.offset_mm;
  m.tilt_rad = c.tilt_deg * kDeg;
  return m;
}

TEST(MisplacedCamera, ProjectsBackThePixelsWhoseRaysTheSimCasts) {
  const Camera& camera = *capture::DefaultSimCamera();
  for (const Case& c : kCases) {
    const capture::MirrorOptics world(camera, Truth(c));
    const MisplacedCamera model(camera, ModelOf(c), c.distortion);
    int checked = 0;
    for (int v = 8; v < 1024; v += 53) {
      for (int u = 8; u < 1024; u += 47) {
        Eigen::Vector3d origin, direction;
        if (world.CastPixel(Eigen::Vector2d(u, v), &origin, &direction) !=
            capture::RayKind::kScene) {
          continue;
        }
        for (double distance_mm : {300.0, 3000.0}) {
          Eigen::Vector2d back;
          ASSERT_TRUE(model.ProjectPoint(origin + distance_mm * direction, &back))
              << u << ", " << v << " at " << distance_mm << " mm";
          EXPECT_LT((back - Eigen::Vector2d(u, v)).norm(), kRoundTripPx) << u << ", " << v;
        }
        Eigen::Vector2d far;
        ASSERT_TRUE(model.ProjectDirection(direction, &far));
        // A direction is a point at infinity: the ray's offset from F no longer matters.
        if (c.offset_mm.isZero()) {
          EXPECT_LT((far - Eigen::Vector2d(u, v)).norm(), kRoundTripPx);
        }
        ++checked;
      }
    }
    EXPECT_GT(checked, 150);
  }
}

TEST(MisplacedCamera, TheRimAndTheReflectionsEdgeAreWhereTheSimsKindsChange) {
  const auto camera = capture::DefaultSimCamera();
  const auto scene = std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 0);
  for (const Case& c : kCases) {
    const capture::NonCentralRenderer sim(*camera, Truth(c), 1024, 1024, scene, {});
    const MisplacedCamera model(*camera, ModelOf(c), c.distortion);
    const RowMatrixX2d rim = model.RimPixels(180);
    const RowMatrixX2d disc = model.DiscPixels(180);
    ASSERT_TRUE(disc.allFinite());
    const Eigen::Vector2d rim_centre = rim.colwise().mean().transpose();
    const Eigen::Vector2d disc_centre = disc.colwise().mean().transpose();
    int rim_checked = 0;
    for (int k = 0; k < 180; ++k) {
      // A pixel and a half either side of each curve, along the radius from its centre.
      const Eigen::Vector2d r = rim.row(k).transpose(), d = disc.row(k).transpose();
      const Eigen::Vector2d ro = (r - rim_centre).normalized(),
                            dout = (d - disc_centre).normalized();
      const Eigen::Vector2d r_out = r + 1.5 * ro, r_in = r - 1.5 * ro;
      const Eigen::Vector2d d_out = d + 1.5 * dout, d_in = d - 1.5 * dout;
      auto kind = [&](const Eigen::Vector2d& p) {
        return sim.kind(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
      };
      EXPECT_EQ(kind(d_in), capture::PixelKind::kReflection) << k;
      EXPECT_EQ(kind(d_out), capture::PixelKind::kScene) << k;
      if (r_out.minCoeff() < 0 || r_out.maxCoeff() > 1023) continue;
      EXPECT_EQ(kind(r_in), capture::PixelKind::kScene) << k;
      EXPECT_EQ(kind(r_out), capture::PixelKind::kHousing) << k;
      ++rim_checked;
    }
    EXPECT_GT(rim_checked, 60);
  }
}

TEST(MisplacedCamera, TheTiltTurnsTheLensTheWayTheConventionSays) {
  // A lens turned by +1 deg about x has its optical axis from +z towards -y, so it sees the
  // mirror's vertex (on +z) towards +v of the image (rows grow along +y of the lens).
  const Camera& camera = *capture::DefaultSimCamera();
  Misplacement m;
  m.tilt_rad = Eigen::Vector2d(1.0 * kDeg, 0.0);
  const MisplacedCamera model(camera, m);
  EXPECT_NEAR(model.optical_axis().y(), -std::sin(1.0 * kDeg), 1e-12);
  Eigen::Vector2d vertex;
  ASSERT_TRUE(model.PixelFromMirror(Eigen::Vector3d(0, 0, 28.1 - std::hypot(28.1, 23.4)), &vertex));
  EXPECT_NEAR(vertex.y() - 511.5, 1300.0 * std::tan(1.0 * kDeg), 1e-6);
}

}  // namespace
}  // namespace omnipolar
