#include "geometry/epipolar.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/conic.h"
#include "geometry/synthetic_scene.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

using testing::RotationAbout;

constexpr double kOnConicPx = 1e-6;  // the bar for exact data

Motion TestMotion() {
  return Motion{RotationAbout({-0.2, 0.1, 1.0}, 0.4), Eigen::Vector3d(250.0, -140.0, 60.0)};
}

Eigen::Matrix3d Row(const ConicRows& rows, Eigen::Index i) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rows.row(i).data());
}

double Distance(const Eigen::Matrix3d& A, const Eigen::Vector2d& u) {
  return ConicDistance(A, u.transpose())(0);
}

class ModelPairTest : public ::testing::TestWithParam<std::tuple<int, int>> {
 protected:
  Camera cam1_ = testing::TestCamera(static_cast<ModelId>(std::get<0>(GetParam())));
  Camera cam2_ = testing::TestCamera(static_cast<ModelId>(std::get<1>(GetParam())));
};

INSTANTIATE_TEST_SUITE_P(AllModels, ModelPairTest,
                         ::testing::Combine(::testing::Range(0, 4), ::testing::Range(0, 4)));

TEST_P(ModelPairTest, EveryCorrespondenceOnItsConicAndEveryEpipoleOnEveryConic) {
  SceneOptions options;
  options.num_points = 60;
  options.seed = testing::SeedFromTestName();
  const SyntheticScene scene = MakeSyntheticScene(cam1_, cam2_, TestMotion(), options);
  const Eigen::Matrix3d E = EssentialFromMotion(scene.motion.R, scene.motion.t);
  const ConicRows conics2 = EpipolarConics(E, scene.u1_true, cam1_, cam2_);
  // Image 1's conics come from E^T, with the roles of the cameras swapped.
  const ConicRows conics1 = EpipolarConics(E.transpose(), scene.u2_true, cam2_, cam1_);
  const Epipoles epipoles = ComputeEpipoles(E, cam1_, cam2_);
  int epipoles_checked = 0;
  for (Eigen::Index i = 0; i < scene.X1.rows(); ++i) {
    const Eigen::Matrix3d A2 = Row(conics2, i), A1 = Row(conics1, i);
    ASSERT_TRUE(A2.allFinite() && A1.allFinite()) << "point " << i;
    EXPECT_NEAR(A2.norm(), 1.0, 1e-12);
    EXPECT_LT(Distance(A2, scene.u2_true.row(i)), kOnConicPx) << "point " << i;
    EXPECT_LT(Distance(A1, scene.u1_true.row(i)), kOnConicPx) << "point " << i;
    for (int k = 0; k < 2; ++k) {
      if (epipoles.image2.row(k).allFinite()) {
        EXPECT_LT(Distance(A2, epipoles.image2.row(k)), kOnConicPx);
        ++epipoles_checked;
      }
      if (epipoles.image1.row(k).allFinite()) {
        EXPECT_LT(Distance(A1, epipoles.image1.row(k)), kOnConicPx);
        ++epipoles_checked;
      }
    }
  }
  EXPECT_GT(epipoles_checked, 0) << "no epipole imaged: the test checks nothing";
  // The batch and the single-point call agree.
  const Eigen::Matrix3d single = EpipolarConic(E, scene.u1_true.row(0), cam1_, cam2_);
  EXPECT_LT((single - Row(conics2, 0)).norm(), 1e-15);
}

TEST_P(ModelPairTest, PhysicalArcRunsFromTheEpipoleTowardsTheMatch) {
  SceneOptions options;
  options.num_points = 10;
  options.seed = testing::SeedFromTestName();
  const SyntheticScene scene = MakeSyntheticScene(cam1_, cam2_, TestMotion(), options);
  const Eigen::Matrix3d E = EssentialFromMotion(scene.motion.R, scene.motion.t);
  Eigen::Vector2d epipole_of_cam1;
  const bool epipole_imaged = cam2_.Project(-(scene.motion.R * scene.motion.t), &epipole_of_cam1);
  for (Eigen::Index i = 0; i < scene.X1.rows(); ++i) {
    const Eigen::Vector2d u1 = scene.u1_true.row(i), u2 = scene.u2_true.row(i);
    const RowMatrixX2d arc = EpipolarArc(E, u1, cam1_, cam2_, scene.motion, 512);
    ASSERT_GT(arc.rows(), 2);
    const Eigen::Matrix3d A2 = EpipolarConic(E, u1, cam1_, cam2_);
    double nearest = INFINITY;
    for (Eigen::Index k = 0; k < arc.rows(); ++k) {
      if (!arc.row(k).allFinite()) continue;
      EXPECT_LT(Distance(A2, arc.row(k)), kOnConicPx);
      nearest = std::min(nearest, (arc.row(k).transpose() - u2).norm());
    }
    // 512 samples along < 180 degrees of the plane: neighbours are a few pixels apart.
    EXPECT_LT(nearest, 10.0) << "the match is not on the physical arc";
    if (epipole_imaged) {
      EXPECT_LT((arc.row(0).transpose() - epipole_of_cam1).norm(), 1e-6);
    }
    // Without the motion the whole imaged conic is drawn, which holds the arc.
    const RowMatrixX2d whole = EpipolarArc(E, u1, cam1_, cam2_, std::nullopt, 1024);
    EXPECT_GE(whole.rows(), arc.rows());
  }
}

// Distorted cameras: the conic is exact in the undistorted pixels, so a correspondence and the
// epipoles (real pixels) lie on it once undistorted, the arc (real pixels) follows the distorted
// curve, and the real pixel itself is off the conic by about the distortion.
class DistortedPairTest : public ::testing::TestWithParam<std::tuple<int, int>> {
 protected:
  static Camera Distorted(int id) {
    const Camera cam = testing::TestCamera(static_cast<ModelId>(id));
    return testing::WithDistortion(cam, testing::TestDistortion(cam.model()));
  }
  Camera cam1_ = Distorted(std::get<0>(GetParam()));
  Camera cam2_ = Distorted(std::get<1>(GetParam()));
};

INSTANTIATE_TEST_SUITE_P(AllModels, DistortedPairTest,
                         ::testing::Combine(::testing::Range(0, 4), ::testing::Range(0, 4)));

Eigen::Vector2d Undistorted(const Camera& cam, const Eigen::Vector2d& u) {
  Eigen::Vector2d out;
  EXPECT_TRUE(cam.UndistortPixel(u, &out)) << u.transpose();
  return out;
}

TEST_P(DistortedPairTest, ConicsAreExactInUndistortedPixelsAndArcsInRealOnes) {
  SceneOptions options;
  options.num_points = 40;
  options.seed = testing::SeedFromTestName();
  const SyntheticScene scene = MakeSyntheticScene(cam1_, cam2_, TestMotion(), options);
  const Eigen::Matrix3d E = EssentialFromMotion(scene.motion.R, scene.motion.t);
  const ConicRows conics2 = EpipolarConics(E, scene.u1_true, cam1_, cam2_);
  const Epipoles epipoles = ComputeEpipoles(E, cam1_, cam2_);
  double largest_real_offset = 0.0;
  int arcs_checked = 0;
  for (Eigen::Index i = 0; i < scene.X1.rows(); ++i) {
    const Eigen::Matrix3d A2 = Row(conics2, i);
    ASSERT_TRUE(A2.allFinite()) << "point " << i;
    const Eigen::Vector2d u2 = scene.u2_true.row(i).transpose();
    EXPECT_LT(Distance(A2, Undistorted(cam2_, u2)), kOnConicPx) << "point " << i;
    largest_real_offset = std::max(largest_real_offset, Distance(A2, u2));
    for (int k = 0; k < 2; ++k) {
      if (!epipoles.image2.row(k).allFinite()) continue;
      EXPECT_LT(Distance(A2, Undistorted(cam2_, epipoles.image2.row(k))), kOnConicPx);
    }
    const RowMatrixX2d arc =
        EpipolarArc(E, scene.u1_true.row(i), cam1_, cam2_, scene.motion, /*samples=*/64);
    for (Eigen::Index j = 0; j < arc.rows(); ++j) {
      if (!arc.row(j).allFinite()) continue;
      EXPECT_LT(Distance(A2, Undistorted(cam2_, arc.row(j))), kOnConicPx) << "arc point " << j;
      ++arcs_checked;
    }
  }
  EXPECT_GT(arcs_checked, 100);
  // The test is not vacuous: real pixels are measurably off the undistorted conic.
  EXPECT_GT(largest_real_offset, 0.5) << "the distortion does not move the pixels off the conic";
}

TEST(EpipolarConic, PlaneThroughMirrorAxisIsADoubleLineThroughTheAxisImage) {
  for (int model = 0; model < 4; ++model) {
    const Camera cam = testing::TestCamera(static_cast<ModelId>(model));
    const Motion motion = TestMotion();
    const Eigen::Vector3d baseline2 = motion.R * motion.t;  // the epipole direction in F2
    // A direction in F2 on the plane spanned by the axis and the baseline.
    // The mirrors see below the horizon; the sphere model is centred on +z.
    const double down = model == 3 ? 1.0 : -1.0;
    const Eigen::Vector3d w2 =
        (0.8 * baseline2.normalized() + 0.5 * down * Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d X2 = 3000.0 * w2;
    const Eigen::Vector3d X1 = motion.R.transpose() * X2 + motion.t;
    Eigen::Vector2d u1, u2;
    ASSERT_TRUE(cam.Project(X1, &u1) && cam.Project(X2, &u2)) << cam.model_name();
    const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
    const Eigen::Matrix3d A2 = EpipolarConic(E, u1, cam, cam);
    EXPECT_EQ(ClassifyConic(A2), ConicKind::kLine) << cam.model_name() << "\n" << A2;
    EXPECT_LT(Distance(A2, u2), kOnConicPx);
    // The image of the axis direction lies on it.
    Eigen::Vector2d axis;
    ASSERT_TRUE(cam.Project(Eigen::Vector3d(0, 0, down), &axis));
    EXPECT_LT(Distance(A2, axis), 1e-6) << cam.model_name();
  }
}

TEST(EpipolarConic, TranslationAlongTheAxisGivesLinesThroughOneEpipole) {
  for (int model = 0; model < 4; ++model) {
    const Camera cam = testing::TestCamera(static_cast<ModelId>(model));
    const Motion motion{RotationAbout({0, 0, 1}, 0.5), Eigen::Vector3d(0, 0, 200.0)};
    SceneOptions options;
    options.num_points = 20;
    options.seed = 5;
    const SyntheticScene scene = MakeSyntheticScene(cam, cam, motion, options);
    const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
    const Epipoles epipoles = ComputeEpipoles(E, cam, cam);
    const int imaged = epipoles.image2.row(0).allFinite() + epipoles.image2.row(1).allFinite();
    // Both epipoles lie on the axis, and each of these cameras sees only one end of it.
    EXPECT_EQ(imaged, 1) << cam.model_name();
    const ConicRows conics = EpipolarConics(E, scene.u1_true, cam, cam);
    for (Eigen::Index i = 0; i < conics.rows(); ++i) {
      EXPECT_EQ(ClassifyConic(Row(conics, i)), ConicKind::kLine) << cam.model_name();
      for (int k = 0; k < 2; ++k) {
        if (epipoles.image2.row(k).allFinite()) {
          EXPECT_LT(Distance(Row(conics, i), epipoles.image2.row(k)), 1e-6);
        }
      }
    }
  }
}

TEST(EpipolarConic, NotImagedAndEpipolePixelsGiveNaN) {
  const Camera cam = testing::PaperHyperbolic();
  const Motion motion = TestMotion();
  const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
  RowMatrixX2d u(3, 2);
  const Epipoles epipoles = ComputeEpipoles(E, cam, cam);
  const Eigen::Vector2d epipole =
      epipoles.image1.row(0).allFinite() ? epipoles.image1.row(0) : epipoles.image1.row(1);
  u << 1e6, 1e6, std::nan(""), 1.0, epipole.x(), epipole.y();
  const ConicRows conics = EpipolarConics(E, u, cam, cam);
  EXPECT_TRUE(conics.array().isNaN().all()) << conics;
  EXPECT_EQ(EpipolarArc(E, u.row(0).transpose(), cam, cam, motion).rows(), 0);
}

TEST(EpipolarArc, RejectsAMotionThatDoesNotGiveE) {
  const Camera cam = testing::PaperHyperbolic();
  const Motion motion = TestMotion();
  const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
  Motion other = motion;
  other.t = Eigen::Vector3d(0, 1, 0);
  Eigen::Vector2d u;
  ASSERT_TRUE(cam.Project(Eigen::Vector3d(1000, 200, -300), &u));
  EXPECT_THROW(EpipolarArc(E, u, cam, cam, other), std::invalid_argument);
}

// The shape of the image conic, decided independently of the conic matrix: the image conic
// meets the image's line at infinity where the plane section of the quadric meets the camera's
// focal plane (the plane through F' parallel to the image). Two real points: hyperbola; none:
// ellipse; touching: parabola. Returns the normalised discriminant of that intersection.
double FocalPlaneDiscriminant(const Camera& cam, const Eigen::Vector3d& n) {
  const double a = cam.mirror_params()[0], b = cam.mirror_params()[1];
  const bool hyperbolic = cam.model() == ModelId::kHyperbolic;
  const double e = hyperbolic ? std::hypot(a, b) : std::sqrt(a * a - b * b);
  const auto quadric = [&](const Eigen::Vector3d& m) {
    const double side = m.head<2>().squaredNorm() / (b * b);
    return std::pow(m.z() + e, 2) / (a * a) + (hyperbolic ? -side : side) - 1.0;
  };
  const Eigen::Vector3d axis = cam.Rc().row(2).transpose();  // the camera's optical axis in F
  const Eigen::Vector3d F_prime(0, 0, -2 * e);
  Eigen::Matrix<double, 2, 3> planes;
  planes << n.transpose(), axis.transpose();
  const Eigen::Vector2d offsets(0.0, axis.dot(F_prime));
  const Eigen::Vector3d P0 = planes.transpose() * (planes * planes.transpose()).inverse() * offsets;
  const Eigen::Vector3d d = n.cross(axis).normalized() * 50.0;  // mm, the mirror's scale
  const double f0 = quadric(P0), fp = quadric(P0 + d), fm = quadric(P0 - d);
  const double c2 = 0.5 * (fp + fm) - f0, c1 = 0.5 * (fp - fm);
  // Normalised by the size of the terms f0 is made of, so that it does not saturate.
  const double f0_terms =
      std::pow(P0.z() + e, 2) / (a * a) + P0.head<2>().squaredNorm() / (b * b) + 1;
  return (c1 * c1 - 4 * c2 * f0) / (c1 * c1 + 4 * std::abs(c2) * f0_terms);
}

TEST(ConicShape, PerspectiveMirrorsMatchTheFocalPlaneCriterion) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal;
  for (const Camera& cam : {Camera(testing::PaperHyperbolic()), Camera(testing::TestElliptic())}) {
    int counts[2] = {0, 0};
    for (int trial = 0; trial < 400; ++trial) {
      const Eigen::Vector3d n(normal(rng), normal(rng), normal(rng));
      const double discriminant = FocalPlaneDiscriminant(cam, n);
      if (std::abs(discriminant) < 1e-6) continue;  // the parabolic case, tested below
      const ConicKind expected = discriminant > 0 ? ConicKind::kHyperbola : ConicKind::kEllipse;
      EXPECT_EQ(ClassifyConic(cam.PlaneConic(n)), expected)
          << cam.model_name() << " n = " << n.transpose();
      ++counts[expected == ConicKind::kEllipse];
    }
    EXPECT_GT(counts[0], 10) << cam.model_name() << ": no hyperbola met";
    EXPECT_GT(counts[1], 10) << cam.model_name() << ": no ellipse met";
  }
}

// docs/design.md §2: on the paper's mirror s^2 = 0.137 is a hyperbola on the mirror (s^2 <
// b^2/(a^2+b^2)) but an ellipse in an image plane perpendicular to the axis. At the depth
// criterion's switch, the image conic is a parabola.
TEST(ConicShape, PaperMirrorEllipseHyperbolaAndParabola) {
  Eigen::Matrix3d K;
  K << 1300, 0, 512, 0, 1300, 512, 0, 0, 1;
  const HyperbolicCamera cam(28.1, 23.4, K);
  const auto normal = [](double s) { return Eigen::Vector3d(std::sqrt(1 - s * s), 0, s); };
  EXPECT_LT(0.137, 23.4 * 23.4 / (28.1 * 28.1 + 23.4 * 23.4));
  EXPECT_EQ(ClassifyConic(cam.PlaneConic(normal(std::sqrt(0.137)))), ConicKind::kEllipse);
  // Bisect s for the switch between hyperbola (steep planes) and ellipse.
  double lo = 1e-3, hi = std::sqrt(0.137);
  ASSERT_EQ(ClassifyConic(cam.PlaneConic(normal(lo))), ConicKind::kHyperbola);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (ClassifyConic(cam.PlaneConic(normal(mid)), 1e-15) == ConicKind::kHyperbola ? lo : hi) = mid;
  }
  EXPECT_EQ(ClassifyConic(cam.PlaneConic(normal(0.5 * (lo + hi)))), ConicKind::kParabola);
  // Independently: at the switch the section touches the focal plane z = -2e. The plane
  // c x + s z = 0 meets it at x0 = 2 e s / c, where the mirror's quadric asks x0 = b^2 / a.
  const double a = 28.1, b = 23.4, e = std::hypot(a, b);
  const double tan_switch = b * b / (2 * a * e);
  EXPECT_NEAR(0.5 * (lo + hi), tan_switch / std::sqrt(1 + tan_switch * tan_switch), 1e-9);
  EXPECT_NEAR(FocalPlaneDiscriminant(cam, normal(0.5 * (lo + hi))), 0.0, 1e-9);
}

TEST(ConicShape, ParabolicMirrorGivesCirclesWithSquarePixels) {
  Eigen::Matrix3d K;
  K << 12, 0, 512, 0, 12, 510, 0, 0, 1;
  const ParabolicCamera cam(20.0, K, RotationAbout({0, 0, 1}, 0.3));
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector3d n(normal(rng), normal(rng), normal(rng));
    const Eigen::Matrix3d A = cam.PlaneConic(n);
    EXPECT_EQ(ClassifyConic(A), ConicKind::kEllipse);
    EXPECT_NEAR(A(0, 1) / A(0, 0), 0.0, 1e-12);
    EXPECT_NEAR(A(1, 1) / A(0, 0), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace omnipolar
