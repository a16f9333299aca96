// Argument checks that throw std::invalid_argument (Python: ValueError) with a message that
// names what was expected and what was given.
#pragma once

#include <Eigen/Core>
#include <sstream>
#include <stdexcept>
#include <string>

namespace omnipolar {

template <typename Derived>
std::string FormatMatrix(const Eigen::DenseBase<Derived>& M) {
  std::ostringstream out;
  out.precision(6);
  out << "[";
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    out << (i ? "; " : "");
    for (Eigen::Index j = 0; j < M.cols(); ++j) out << (j ? ", " : "") << M(i, j);
  }
  out << "]";
  return out.str();
}

[[noreturn]] inline void ThrowInvalid(const std::string& message) {
  throw std::invalid_argument(message);
}

template <typename Derived>
void CheckFinite(const Eigen::DenseBase<Derived>& M, const char* what) {
  if (!M.allFinite()) {
    ThrowInvalid(std::string(what) + " must be finite, got " + FormatMatrix(M));
  }
}

inline void CheckPositive(double value, const char* what) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    std::ostringstream out;
    out << what << " must be a finite number > 0, got " << value;
    ThrowInvalid(out.str());
  }
}

}  // namespace omnipolar
