#include "geometry/test_cameras.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>

namespace omnipolar::testing {

Eigen::Matrix3d RotationAbout(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

HyperbolicCamera PaperHyperbolic() {
  Eigen::Matrix3d K;
  K << 1300.0, 0.8, 512.3, 0.0, 1290.0, 509.6, 0.0, 0.0, 1.0;
  return HyperbolicCamera(28.1, 23.4, K, RotationAbout({1, 0.3, 0}, 0.01), 30.0);
}

EllipticCamera TestElliptic() {
  Eigen::Matrix3d K;
  K << 540.0, 0.3, 511.2, 0.0, 536.0, 513.9, 0.0, 0.0, 1.0;
  return EllipticCamera(30.0, 20.0, K, RotationAbout({0.2, 1, 0}, 0.008));
}

ParabolicCamera TestParabolic() {
  Eigen::Matrix3d K;
  K << 12.0, 0.01, 512.0, 0.0, 12.1, 510.0, 0.0, 0.0, 1.0;
  return ParabolicCamera(20.0, K, RotationAbout({0, 0, 1}, 0.17), 40.0);
}

UnifiedCamera TestUnified() {
  Eigen::Matrix3d K;
  K << 300.0, 0.2, 512.0, 0.0, 301.0, 510.0, 0.0, 0.0, 1.0;
  return UnifiedCamera(0.9, K);
}

Camera TestCamera(ModelId id) {
  return VisitModel(id, [](auto model) { return MakeTestCamera<decltype(model)>(); });
}

RadTan TestDistortion(ModelId id) {
  switch (id) {
    case ModelId::kHyperbolic:  // |w| <= 0.38: ~17 px at the rim
      return {-0.25, 0.08, 1e-3, -2e-3};
    case ModelId::kElliptic:  // |w| <= 0.91: ~45 px at the edge
      return {-0.12, 0.02, 5e-4, 1e-3};
    case ModelId::kParabolic:  // |w| / b <= 2: ~40 px at the rim
      return {-0.03, 0.002, 3e-4, -2e-4};
    case ModelId::kUnified:
      break;
  }
  return {-0.3, 0.02, 1e-3, -5e-4};  // fold at r^2 = 1.30
}

Camera WithDistortion(const Camera& c, const RadTan& distortion) {
  return MakeCamera(c.model(), c.mirror_params(), c.K(), c.Rc(), c.rim_radius(), distortion);
}

std::uint64_t SeedFromTestName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return std::hash<std::string>{}(std::string(info->test_suite_name()) + "." + info->name());
}

}  // namespace omnipolar::testing
