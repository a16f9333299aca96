// Placeholder until its part lands: binds nothing yet.
#include <nanobind/nanobind.h>

namespace omnipolar::python {
void BindRefine(nanobind::module_& /*m*/) {}
}  // namespace omnipolar::python
