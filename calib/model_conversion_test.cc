#include "calib/model_conversion.h"

#include <gtest/gtest.h>

#include <random>

#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

// Both projections are closed forms a few operations long: they agree to rounding, ~1e-13
// relative; 1e-9 relative (the brief's bound) leaves room near the image's outer edge.
constexpr double kRelativePixelTolerance = 1e-9;
constexpr double kParameterTolerance = 1e-12;

Camera AlignedTestCamera(ModelId id) {
  const Camera c = testing::TestCamera(id);
  const auto& p = c.mirror_params();
  switch (id) {
    case ModelId::kHyperbolic:
      return HyperbolicCamera(p[0], p[1], c.K());
    case ModelId::kElliptic:
      return EllipticCamera(p[0], p[1], c.K());
    default:
      return c;  // the parabolic test camera's Rc is a turn about z: convertible
  }
}

class ModelConversionTest : public ::testing::TestWithParam<ModelId> {};

// Over the whole sphere of directions: every point the mirror camera images, the unified
// camera images at the same pixel (in its frame, X_u = unified_from_mirror X).
TEST_P(ModelConversionTest, SamePixelsOverTheWholeMirror) {
  const Camera mirror = AlignedTestCamera(GetParam());
  const UnifiedEquivalent unified = UnifiedFromMirror(mirror);
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  int imaged = 0, only_unified = 0;
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d X =
        1000.0 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    Eigen::Vector2d u_mirror, u_unified;
    const bool in_mirror = mirror.Project(X, &u_mirror);
    const bool in_unified = unified.camera.Project(unified.unified_from_mirror * X, &u_unified);
    if (!in_mirror) {
      only_unified += in_unified;
      continue;
    }
    ++imaged;
    ASSERT_TRUE(in_unified) << "X = " << X.transpose();
    worst = std::max(worst, (u_mirror - u_unified).norm() / std::max(1.0, u_mirror.norm()));
  }
  EXPECT_GT(imaged, 2000);
  EXPECT_LT(worst, kRelativePixelTolerance);
  // The unified sphere has no rim: it may image more (beyond the rims of the test mirrors).
  RecordProperty("only_unified", only_unified);
}

TEST_P(ModelConversionTest, RoundTripGivesTheMirrorBack) {
  const Camera mirror = AlignedTestCamera(GetParam());
  const UnifiedEquivalent unified = UnifiedFromMirror(mirror);
  const MirrorEquivalent back =
      MirrorFromUnified(unified.camera, GetParam(), mirror.mirror_params()[0]);
  ASSERT_EQ(back.camera.model(), mirror.model());
  for (size_t k = 0; k < mirror.mirror_params().size(); ++k) {
    EXPECT_NEAR(back.camera.mirror_params()[k], mirror.mirror_params()[k],
                kParameterTolerance * mirror.mirror_params()[k]);
  }
  // The parabolic camera's turn about z lives in the frame map, not in K.
  const Eigen::Matrix3d K_expected = mirror.K();
  EXPECT_LT((back.camera.K() - K_expected).cwiseAbs().maxCoeff(),
            kParameterTolerance * K_expected.norm());
  const Eigen::Matrix3d D = back.mirror_from_unified * unified.unified_from_mirror;
  EXPECT_LT((D - mirror.Rc()).cwiseAbs().maxCoeff(), kParameterTolerance);
}

INSTANTIATE_TEST_SUITE_P(Mirrors, ModelConversionTest,
                         ::testing::Values(ModelId::kHyperbolic, ModelId::kElliptic,
                                           ModelId::kParabolic));

// Geyer-Daniilidis' form xi = d / sqrt(d^2 + 4p^2), d = 2e, 4p = 2b^2/a (the latus rectum), for
// the paper's mirror.
TEST(ModelConversion, HyperbolicXiMatchesGeyerDaniilidis) {
  const double a = 28.1, b = 23.4, e = std::hypot(a, b);
  const double p[2] = {a, b};
  const double d = 2.0 * e, p_gd = b * b / (2.0 * a);
  EXPECT_NEAR(UnifiedShapeOf(ModelId::kHyperbolic, p).xi, d / std::hypot(d, 2.0 * p_gd), 1e-15);
}

TEST(ModelConversion, RefusesWhatHasNoExactEquivalent) {
  // PaperHyperbolic's lens is tilted by 0.01 rad.
  EXPECT_THROW(UnifiedFromMirror(testing::PaperHyperbolic()), std::invalid_argument);
  EXPECT_THROW(UnifiedFromMirror(testing::TestUnified()), std::invalid_argument);
  const UnifiedCamera u = testing::TestUnified();  // xi = 0.9
  EXPECT_THROW(MirrorFromUnified(u, ModelId::kParabolic, 20.0), std::invalid_argument);
  EXPECT_THROW(MirrorFromUnified(UnifiedCamera(1.0, u.K()), ModelId::kHyperbolic, 20.0),
               std::invalid_argument);
  EXPECT_THROW(MirrorFromUnified(u, ModelId::kElliptic, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
