// omnipolar._core: the one extension module; each C++ module binds itself from its own file.
#include <nanobind/nanobind.h>

namespace omnipolar::python {
void BindGeometry(nanobind::module_& m);
void BindCapture(nanobind::module_& m);
void BindFeatures(nanobind::module_& m);
void BindRefine(nanobind::module_& m);
void BindCalibRim(nanobind::module_& calib);
void BindCalibModel(nanobind::module_& calib);
void BindCalibDetect(nanobind::module_& calib);
void BindCalibRig(nanobind::module_& calib);
void BindCalibAlign(nanobind::module_& calib);
}  // namespace omnipolar::python

NB_MODULE(_core, m) {
  m.doc() = "omnipolar's C++ core: central catadioptric geometry (Svoboda & Pajdla, IJCV 2002).";
  omnipolar::python::BindGeometry(m);
  omnipolar::python::BindCapture(m);
  omnipolar::python::BindFeatures(m);
  omnipolar::python::BindRefine(m);
  nanobind::module_ calib = m.def_submodule(
      "calib", "Mirror-rim fit, the rendered pattern of Fig. 7, alignment and calibration.");
  omnipolar::python::BindCalibRim(calib);
  omnipolar::python::BindCalibModel(calib);
  omnipolar::python::BindCalibDetect(calib);
  omnipolar::python::BindCalibRig(calib);
  omnipolar::python::BindCalibAlign(calib);
}
