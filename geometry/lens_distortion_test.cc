#include "geometry/lens_distortion.h"

#include <gtest/gtest.h>

#include <vector>

namespace omnipolar {
namespace {

// Lenses from none to a strong barrel: the catadioptric lenses of the real sets fit
// k1 in -0.4..0.1 with p of order 1e-3.
const std::vector<RadTan> kLenses = {{0.0, 0.0, 0.0, 0.0},
                                     {-0.05, 0.01, 0.001, -0.001},
                                     {-0.3, 0.1, 0.002, 0.003},
                                     {0.2, -0.05, -0.004, 0.002}};
constexpr double kRoundTrip = 1e-13;  // relative: Newton converges to rounding

TEST(LensDistortion, MatchesTheFormulaAtOnePoint) {
  const RadTan d = {-0.05, 0.01, 0.001, -0.001};
  double xd, yd;
  Distort(d.data(), 0.3, -0.2, &xd, &yd);
  // r2 = 0.13, s = 1 - 0.0065 + 0.000169 = 0.993669
  EXPECT_NEAR(xd, 0.3 * 0.993669 + 2 * 0.001 * 0.3 * -0.2 + -0.001 * (0.13 + 2 * 0.09), 1e-15);
  EXPECT_NEAR(yd, -0.2 * 0.993669 + 0.001 * (0.13 + 2 * 0.04) + 2 * -0.001 * 0.3 * -0.2, 1e-15);
}

TEST(LensDistortion, UndistortInvertsDistortOverTheField) {
  for (const RadTan& d : kLenses) {
    for (double x = -0.8; x <= 0.8; x += 0.05) {
      for (double y = -0.8; y <= 0.8; y += 0.05) {
        double xd, yd, xu, yu;
        Distort(d.data(), x, y, &xd, &yd);
        if (!(DistortJacobian(d.data(), x, y).determinant() > 0.0)) continue;  // folded
        ASSERT_TRUE(Undistort(d.data(), xd, yd, &xu, &yu)) << d[0] << " at " << x << ", " << y;
        EXPECT_NEAR(xu, x, kRoundTrip * (1 + std::abs(x)));
        EXPECT_NEAR(yu, y, kRoundTrip * (1 + std::abs(y)));
      }
    }
  }
}

TEST(LensDistortion, JacobianMatchesFiniteDifferences) {
  constexpr double h = 1e-6;
  for (const RadTan& d : kLenses) {
    for (const auto& [x, y] : std::vector<std::pair<double, double>>{{0.1, 0.2}, {-0.6, 0.4}}) {
      const Eigen::Matrix2d J = DistortJacobian(d.data(), x, y);
      double xp, yp, xm, ym;
      Distort(d.data(), x + h, y, &xp, &yp);
      Distort(d.data(), x - h, y, &xm, &ym);
      EXPECT_NEAR(J(0, 0), (xp - xm) / (2 * h), 1e-8);
      EXPECT_NEAR(J(1, 0), (yp - ym) / (2 * h), 1e-8);
      Distort(d.data(), x, y + h, &xp, &yp);
      Distort(d.data(), x, y - h, &xm, &ym);
      EXPECT_NEAR(J(0, 1), (xp - xm) / (2 * h), 1e-8);
      EXPECT_NEAR(J(1, 1), (yp - ym) / (2 * h), 1e-8);
    }
  }
}

TEST(LensDistortion, BeyondTheFoldThereIsNoRay) {
  // s = 1 - 0.5 r2 has its radial fold where d(r s)/dr = 1 - 1.5 r2 = 0: r = 0.816, r_d = 0.544.
  const RadTan barrel = {-0.5, 0.0, 0.0, 0.0};
  double x, y;
  EXPECT_TRUE(Undistort(barrel.data(), 0.5, 0.0, &x, &y));
  EXPECT_FALSE(Undistort(barrel.data(), 0.6, 0.0, &x, &y));  // no point distorts to it
}

}  // namespace
}  // namespace omnipolar
