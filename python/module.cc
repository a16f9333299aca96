// omnipolar._core: the one extension module; each C++ module binds itself from its own file.
#include <nanobind/nanobind.h>

namespace omnipolar::python {
void BindGeometry(nanobind::module_& m);
void BindCapture(nanobind::module_& m);
}

NB_MODULE(_core, m) {
  m.doc() = "omnipolar's C++ core: central catadioptric geometry (Svoboda & Pajdla, IJCV 2002).";
  omnipolar::python::BindGeometry(m);
  omnipolar::python::BindCapture(m);
}
