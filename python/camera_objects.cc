#include "camera_objects.h"

#include <cmath>
#include <sstream>

#include "arrays.h"
#include "geometry/check.h"

namespace omnipolar::python {

RadTan DistortionArgument(nb::handle distortion) {
  RadTan d = {0.0, 0.0, 0.0, 0.0};
  if (distortion.is_none()) return d;
  const InArray a = AsArray(distortion, "distortion");
  if (a.ndim() != 1 || a.shape(0) != 4) {
    ThrowInvalid("distortion must be (k1, k2, p1, p2): 4 numbers, got shape " + ShapeOf(a));
  }
  for (int k = 0; k < 4; ++k) d[k] = a.data()[k];
  // The Camera constructor checks finiteness and names the values.
  return d;
}

nb::object CameraObject(const Camera& c) {
  const auto& p = c.mirror_params();
  const RadTan& d = c.distortion();
  switch (c.model()) {
    case ModelId::kHyperbolic:
      return nb::cast(HyperbolicCamera(p[0], p[1], c.K(), c.Rc(), c.rim_radius(), d));
    case ModelId::kElliptic:
      return nb::cast(EllipticCamera(p[0], p[1], c.K(), c.Rc(), c.rim_radius(), d));
    case ModelId::kParabolic:
      return nb::cast(ParabolicCamera(p[0], c.K(), c.Rc(), c.rim_radius(), d));
    case ModelId::kUnified:
      break;
  }
  return nb::cast(UnifiedCamera(p[0], c.K(), d));
}

}  // namespace omnipolar::python
