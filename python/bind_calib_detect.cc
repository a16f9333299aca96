// Placeholder until its part lands: binds nothing yet.
#include <nanobind/nanobind.h>

namespace omnipolar::python {
void BindCalibDetect(nanobind::module_& /*calib*/) {}
}  // namespace omnipolar::python
