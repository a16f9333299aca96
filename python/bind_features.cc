// Placeholder until its part lands: binds nothing yet.
#include <nanobind/nanobind.h>

namespace omnipolar::python {
void BindFeatures(nanobind::module_& /*m*/) {}
}  // namespace omnipolar::python
