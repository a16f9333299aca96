#include "arrays.h"

#include <nanobind/stl/string.h>
#include <sys/mman.h>

#include <cmath>
#include <cstdlib>
#include <new>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar::python {

std::string ShapeOf(const InArray& a) {
  std::ostringstream out;
  out << "(";
  for (size_t i = 0; i < a.ndim(); ++i) out << (i ? ", " : "") << a.shape(i);
  out << (a.ndim() == 1 ? ",)" : ")");
  return out.str();
}

InArray AsArray(nb::handle obj, const char* name) {
  InArray array;
  // Fast path: already a float64 array (nanobind converts dtype and layout of arrays itself).
  if (nb::try_cast(obj, array, /*convert=*/true)) return array;
  nb::object converted;
  try {
    static nb::object asarray = nb::module_::import_("numpy").attr("asarray");
    converted = asarray(obj, "float64");
  } catch (const nb::python_error&) {
    ThrowInvalid(std::string(name) + " must be an array of numbers, got " +
                 nb::cast<std::string>(nb::str(obj.type())));
  }
  if (!nb::try_cast(converted, array, true)) {
    ThrowInvalid(std::string(name) + " could not be read as a float64 array");
  }
  return array;
}

Points AsPoints(nb::handle obj, int dim, const char* name, bool allow_nan) {
  InArray a = AsArray(obj, name);
  const bool single = a.ndim() == 1;
  if (!((a.ndim() == 2 && a.shape(1) == static_cast<size_t>(dim)) ||
        (single && a.shape(0) == static_cast<size_t>(dim)))) {
    std::ostringstream out;
    out << name << " must have shape (N, " << dim << ") or (" << dim << ",), got " << ShapeOf(a);
    ThrowInvalid(out.str());
  }
  const Eigen::Index n = single ? 1 : static_cast<Eigen::Index>(a.shape(0));
  if (!allow_nan) {
    const double* values = a.data();
    const size_t count = static_cast<size_t>(n) * dim;
    for (size_t k = 0; k < count; ++k) {
      if (std::isfinite(values[k])) continue;
      const size_t row = k / dim;
      std::ostringstream out;
      out << name << " must be finite, got "
          << FormatMatrix(Eigen::Map<const Eigen::RowVectorXd>(values + row * dim, dim))
          << " in row " << row;
      ThrowInvalid(out.str());
    }
  }
  return Points{a, n, single};
}

namespace {

template <int kRows, int kCols>
Eigen::Matrix<double, kRows, kCols> Fixed(nb::handle obj, const char* name) {
  InArray a = AsArray(obj, name);
  const bool matrix = kCols > 1;
  const bool ok = matrix ? (a.ndim() == 2 && a.shape(0) == kRows && a.shape(1) == kCols)
                         : (a.ndim() == 1 && a.shape(0) == kRows);
  if (!ok) {
    std::ostringstream out;
    out << name << " must have shape (" << kRows << (matrix ? ", " + std::to_string(kCols) : ",")
        << "), got " << ShapeOf(a);
    ThrowInvalid(out.str());
  }
  const Eigen::Matrix<double, kRows, kCols> M =
      Eigen::Map<const Eigen::Matrix<double, kRows, kCols, matrix ? Eigen::RowMajor : 0>>(a.data());
  CheckFinite(M, name);
  return M;
}

}  // namespace

Eigen::Matrix3d AsMatrix3(nb::handle obj, const char* name) { return Fixed<3, 3>(obj, name); }
Eigen::Vector3d AsVector3(nb::handle obj, const char* name) { return Fixed<3, 1>(obj, name); }
Eigen::Vector2d AsVector2(nb::handle obj, const char* name) { return Fixed<2, 1>(obj, name); }

namespace {

// Batches from this size are placed on 2 MiB pages where the kernel offers them: a fresh
// 72 MB array of a million conics otherwise costs ~18k page faults, half the time of filling it.
constexpr size_t kHugePage = size_t{2} << 20;

double* Allocate(size_t bytes) {
  void* storage = nullptr;
  if (bytes >= kHugePage) {
    const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    if (posix_memalign(&storage, kHugePage, rounded) == 0) {
      madvise(storage, rounded, MADV_HUGEPAGE);  // advice only: failure changes nothing
      return static_cast<double*>(storage);
    }
  }
  storage = std::malloc(std::max<size_t>(bytes, sizeof(double)));
  if (!storage) throw std::bad_alloc();
  return static_cast<double*>(storage);
}

}  // namespace

OutArray NewArray(const std::vector<size_t>& shape, double** data) {
  size_t count = 1;
  for (size_t extent : shape) count *= extent;
  double* storage = Allocate(count * sizeof(double));
  nb::capsule owner(storage, [](void* p) noexcept { std::free(p); });
  *data = storage;
  return OutArray(storage, shape.size(), shape.data(), owner);
}

OutArray ToNumpy(std::vector<double> values, std::vector<size_t> shape) {
  auto* owned = new std::vector<double>(std::move(values));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<double>*>(p); });
  return OutArray(owned->data(), shape.size(), shape.data(), owner);
}

}  // namespace omnipolar::python
