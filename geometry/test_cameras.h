// Cameras for the tests: one per model, with skew, non-square pixels and a tilted lens where
// the model allows, so that no test passes only for the ideal case.
#pragma once

#include <Eigen/Geometry>
#include <random>

#include "geometry/camera.h"

namespace omnipolar::testing {

HyperbolicCamera PaperHyperbolic();  // a = 28.1, b = 23.4 (the paper's), rim 30 mm
EllipticCamera TestElliptic();       // a = 30, b = 20, the half around F
ParabolicCamera TestParabolic();     // b = 20, rim 40 mm, Rc about z
UnifiedCamera TestUnified();         // xi = 0.9

template <typename Model>
Camera MakeTestCamera() {
  if constexpr (Model::kId == ModelId::kHyperbolic)
    return PaperHyperbolic();
  else if constexpr (Model::kId == ModelId::kElliptic)
    return TestElliptic();
  else if constexpr (Model::kId == ModelId::kParabolic)
    return TestParabolic();
  else
    return TestUnified();
}

Camera TestCamera(ModelId id);

// The same cameras with a lens distortion of their size: tens of pixels at the image's edge,
// tangential terms of the order real lenses fit. The unified one has a radial fold inside its
// image (r = 1.14), so that the lens's field ends inside the view.
RadTan TestDistortion(ModelId id);
Camera WithDistortion(const Camera& camera, const RadTan& distortion);
template <typename Model>
Camera MakeDistortedTestCamera() {
  return WithDistortion(MakeTestCamera<Model>(), TestDistortion(Model::kId));
}

// A seed from the running test's name, printed by the caller on failure.
std::uint64_t SeedFromTestName();

Eigen::Matrix3d RotationAbout(const Eigen::Vector3d& axis, double angle_rad);

}  // namespace omnipolar::testing
