// Cameras at the binding boundary: the distortion argument of every constructor, and the
// Python object of a C++ Camera's own class (HyperbolicCamera, ...), never a bare Camera.
#pragma once

#include <nanobind/nanobind.h>

#include "geometry/camera.h"

namespace omnipolar::python {

namespace nb = nanobind;

// None -> no distortion; else 4 finite numbers (k1, k2, p1, p2). Throws std::invalid_argument
// (ValueError) naming what came otherwise.
RadTan DistortionArgument(nb::handle distortion);

// A copy of `camera` (its distortion included) as an object of its model's class.
nb::object CameraObject(const Camera& camera);

}  // namespace omnipolar::python
