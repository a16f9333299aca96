// numpy <-> Eigen at the binding boundary: float64 arrays in (converted when they are not),
// shapes checked with a message that names the expected and actual shape, arrays out without
// a copy (the Eigen result is moved into the array's owner).
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <Eigen/Core>
#include <string>
#include <vector>

namespace omnipolar::python {

namespace nb = nanobind;
using InArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using OutArray = nb::ndarray<nb::numpy, double>;

// `obj` as a C-contiguous float64 array (anything numpy.asarray takes).
InArray AsArray(nb::handle obj, const char* name);

// A batch of points with `dim` coordinates: (N, dim), or (dim,) for one point (`single` set).
struct Points {
  InArray array;
  Eigen::Index n;
  bool single;
  template <int kDim>
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, kDim, Eigen::RowMajor>> rows() const {
    return {array.data(), n, kDim};
  }
};
Points AsPoints(nb::handle obj, int dim, const char* name, bool allow_nan = false);

Eigen::Matrix3d AsMatrix3(nb::handle obj, const char* name);
Eigen::Vector3d AsVector3(nb::handle obj, const char* name);
Eigen::Vector2d AsVector2(nb::handle obj, const char* name);

std::string ShapeOf(const InArray& a);

// A new numpy array of the given shape, uninitialised (no zero-fill of a large batch); *data
// receives its storage.
OutArray NewArray(const std::vector<size_t>& shape, double** data);

// Moves `values` into a new numpy array of the given shape.
OutArray ToNumpy(std::vector<double> values, std::vector<size_t> shape);

// The values of M in row-major order, as a numpy array of the given shape.
template <typename Derived>
OutArray ToNumpy(const Eigen::DenseBase<Derived>& M, std::vector<size_t> shape) {
  using RowMajorXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  double* data = nullptr;
  OutArray array = NewArray(shape, &data);
  Eigen::Map<RowMajorXd>(data, M.rows(), M.cols()) = M;
  return array;
}

template <typename Derived>
OutArray MatrixToNumpy(const Eigen::DenseBase<Derived>& M) {
  return ToNumpy(M, {static_cast<size_t>(M.rows()), static_cast<size_t>(M.cols())});
}

// Rows of a batch, or the first row alone when the input was a single point.
template <typename Derived>
OutArray RowsToNumpy(const Eigen::DenseBase<Derived>& M, bool single) {
  if (single) return ToNumpy(M, {static_cast<size_t>(M.cols())});
  return MatrixToNumpy(M);
}

}  // namespace omnipolar::python
