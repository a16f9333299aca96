#include "geometry/conic.h"

#include <gtest/gtest.h>

#include <cmath>

namespace omnipolar {
namespace {

// A conic in pixel coordinates from its equation's coefficients
// a u^2 + b uv + c v^2 + d u + e v + f = 0.
Eigen::Matrix3d Conic(double a, double b, double c, double d, double e, double f) {
  Eigen::Matrix3d A;
  A << a, b / 2, d / 2, b / 2, c, e / 2, d / 2, e / 2, f;
  return A;
}

// The same conic seen after u -> s u + o (a change of pixel scale and origin).
Eigen::Matrix3d Moved(const Eigen::Matrix3d& A, double s, const Eigen::Vector2d& o) {
  Eigen::Matrix3d T_inv = Eigen::Matrix3d::Identity();
  T_inv.topLeftCorner<2, 2>() /= s;
  T_inv.col(2).head<2>() = -o / s;
  return T_inv.transpose() * A * T_inv;
}

const char* Kind(const Eigen::Matrix3d& A) { return ConicKindName(ClassifyConic(A)).data(); }

TEST(ClassifyConic, EveryKindAtEveryScaleAndPlace) {
  struct Case {
    Eigen::Matrix3d A;
    const char* kind;
  };
  const Case cases[] = {
      {Conic(1, 0, 1, 0, 0, -1), "ellipse"},     // unit circle
      {Conic(1, 0, 1e-4, 0, 0, -1), "ellipse"},  // axes 1 and 100
      {Conic(1, 0, -1, 0, 0, -1), "hyperbola"}, {Conic(1, 0, 0, 0, -1, 0), "parabola"},  // v = u^2
      {Conic(1, 0, 0, 0, 0, 0), "line"},   // double line u = 0
      {Conic(1, 0, -1, 0, 0, 0), "line"},  // line pair u = +-v
      {Conic(0, 0, 0, 1, 2, -3), "line"},  // one line (with the line at infinity)
      {Conic(1, 0, 1, 0, 0, 0), "empty"},  // a single real point
      {Conic(1, 0, 1, 0, 0, 1), "empty"},  // imaginary ellipse
  };
  for (const Case& c : cases) {
    for (double s : {1e-2, 1.0, 1e3}) {
      for (const Eigen::Vector2d& o : {Eigen::Vector2d(0, 0), Eigen::Vector2d(512, 380)}) {
        EXPECT_STREQ(Kind(Moved(c.A, s, o)), c.kind)
            << "A = " << c.A << "\nscale " << s << " origin " << o.transpose();
      }
    }
  }
}

// A small circle far from the origin is badly conditioned in raw pixels, yet an ellipse.
TEST(ClassifyConic, SmallCircleFarFromOrigin) {
  EXPECT_STREQ(Kind(Conic(1, 0, 1, -1000, -1000, 500000 - 25)), "ellipse");  // r = 5 at (500, 500)
}

TEST(ClassifyConic, NearlyParabolicStillAnEllipseBeyondTolerance) {
  EXPECT_STREQ(Kind(Conic(1, 0, 1e-6, 0, -1, 0)), "ellipse");
  EXPECT_STREQ(Kind(Conic(1, 0, -1e-6, 0, -1, 0)), "hyperbola");
  EXPECT_STREQ(Kind(Conic(1, 0, 1e-13, 0, -1, 0)), "parabola");
}

TEST(ClassifyConic, RejectsZeroAndNaN) {
  EXPECT_THROW(ClassifyConic(Eigen::Matrix3d::Zero()), std::invalid_argument);
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  A(1, 2) = std::nan("");
  EXPECT_THROW(ClassifyConic(A), std::invalid_argument);
}

TEST(ConicDistance, CircleLineAndDoubleLine) {
  RowMatrixX2d u(3, 2);
  u << 512 + 100.5, 380, 512, 380 + 99.5, 700, 10;
  // Circle radius 100 at (512, 380): distances 0.5 and 0.5 to first order.
  const Eigen::VectorXd d = ConicDistance(Moved(Conic(1, 0, 1, 0, 0, -1e4), 1, {512, 380}), u);
  EXPECT_NEAR(d(0), 0.5, 2e-3);
  EXPECT_NEAR(d(1), 0.5, 2e-3);
  // The double line v = 380 (u^T l l^T u with l = (0, 1, -380)): exact distances.
  const Eigen::Vector3d l(0, 1, -380);
  const Eigen::VectorXd dl = ConicDistance(l * l.transpose(), u);
  EXPECT_NEAR(dl(0), 0.0, 1e-9);
  EXPECT_NEAR(dl(1), 99.5, 1e-9);
  EXPECT_NEAR(dl(2), 370.0, 1e-9);
  // A line with the line at infinity (the parabolic mirror's degenerate conic): exact too.
  const Eigen::Vector3d inf(0, 0, 1);
  const Eigen::VectorXd dp = ConicDistance(l * inf.transpose() + inf * l.transpose(), u);
  EXPECT_NEAR(dp(2), 370.0, 1e-9);
}

}  // namespace
}  // namespace omnipolar
