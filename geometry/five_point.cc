#include "geometry/five_point.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

using Matrix10d = Eigen::Matrix<double, 10, 10>;

// The sample spans less than 5 constraints when its smallest pivot is this far below the
// largest (exact duplicates give ~1e-16); the elimination is singular likewise.
constexpr double kRankTolerance = 1e-12;
// A Sturm remainder this small (the sequence is normalised to a largest coefficient of 1) is
// zero: the polynomial has a repeated root and the sequence ends at their common factor.
constexpr double kZeroRemainder = 1e-13;
// A solution whose cubics are this small (relative to their coefficients and monomials) is not
// worth a Gauss-Newton step.
constexpr double kMetToRounding = 1e-11;

// ---- Polynomials in (x, y, z) of degree <= 3. A linear one is held over v = (x, y, z, 1), a
// quadratic one over the products v_a v_b (a <= b), a cubic one over Nistér's 20 monomials.

struct Exponents {
  int x, y, z;
};
// Nistér's order: x^3 y^3 x^2y xy^2 x^2z x^2 y^2z y^2 xyz xy | xz^2 xz x yz^2 yz y z^3 z^2 z 1.
// Gauss-Jordan eliminates the first ten, so that rows (4, 5), (6, 7), (8, 9) differ by a
// factor z in their leading monomial.
constexpr Exponents kCubic[20] = {{3, 0, 0}, {0, 3, 0}, {2, 1, 0}, {1, 2, 0}, {2, 0, 1},
                                  {2, 0, 0}, {0, 2, 1}, {0, 2, 0}, {1, 1, 1}, {1, 1, 0},
                                  {1, 0, 2}, {1, 0, 1}, {1, 0, 0}, {0, 1, 2}, {0, 1, 1},
                                  {0, 1, 0}, {0, 0, 3}, {0, 0, 2}, {0, 0, 1}, {0, 0, 0}};
constexpr int kPairs[10][2] = {{0, 0}, {0, 1}, {0, 2}, {0, 3}, {1, 1},
                               {1, 2}, {1, 3}, {2, 2}, {2, 3}, {3, 3}};

constexpr Exponents OfVariable(int a) { return {a == 0, a == 1, a == 2}; }

// Where (pair q) * v_c lands among the cubic monomials: index 4 q + c.
struct CubicIndex {
  int of[40];
};
constexpr CubicIndex MakeCubicIndex() {
  CubicIndex table{};
  for (int q = 0; q < 10; ++q) {
    for (int c = 0; c < 4; ++c) {
      const Exponents a = OfVariable(kPairs[q][0]), b = OfVariable(kPairs[q][1]), d = OfVariable(c);
      const Exponents sum{a.x + b.x + d.x, a.y + b.y + d.y, a.z + b.z + d.z};
      table.of[4 * q + c] = -1;
      for (int m = 0; m < 20; ++m) {
        if (kCubic[m].x == sum.x && kCubic[m].y == sum.y && kCubic[m].z == sum.z) {
          table.of[4 * q + c] = m;
        }
      }
    }
  }
  return table;
}
constexpr CubicIndex kCubicIndex = MakeCubicIndex();

using Linear = std::array<double, 4>;
using Quadratic = std::array<double, 10>;
using Square = std::array<double, 16>;       // v_a v_b over all (a, b), before folding
using PseudoCubic = std::array<double, 40>;  // (pair q) * v_c, before collapsing

void AddOuter(const Linear& a, const Linear& b, double s, Square* S) {
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) (*S)[4 * i + j] += s * a[i] * b[j];
  }
}

Quadratic Fold(const Square& S) {
  Quadratic q;
  for (int k = 0; k < 10; ++k) {
    const int a = kPairs[k][0], b = kPairs[k][1];
    q[k] = a == b ? S[5 * a] : S[4 * a + b] + S[4 * b + a];
  }
  return q;
}

void AddProduct(const Quadratic& q, const Linear& l, PseudoCubic* P) {
  for (int i = 0; i < 10; ++i) {
    for (int c = 0; c < 4; ++c) (*P)[4 * i + c] += q[i] * l[c];
  }
}

// The 10 x 20 coefficients of det E = 0 and 2 E E^T E - trace(E E^T) E = 0 for
// E = x X + y Y + z Z + W, where basis column k of `null` holds X, Y, Z, W row-major.
Eigen::Matrix<double, 10, 20> CubicConstraints(const Eigen::Matrix<double, 9, 4>& null) {
  Linear e[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 4; ++k) e[i][j][k] = null(3 * i + j, k);
    }
  }
  Quadratic eet[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) {
      Square S = {};
      for (int k = 0; k < 3; ++k) AddOuter(e[i][k], e[j][k], 1.0, &S);
      eet[i][j] = eet[j][i] = Fold(S);
    }
  }
  PseudoCubic rows[10] = {};
  // 2 E E^T E - trace(E E^T) E = M E with M = 2 E E^T - trace(E E^T) I.
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      Quadratic M;
      for (int q = 0; q < 10; ++q) {
        M[q] = 2.0 * eet[i][k][q] - (i == k ? eet[0][0][q] + eet[1][1][q] + eet[2][2][q] : 0.0);
      }
      for (int j = 0; j < 3; ++j) AddProduct(M, e[k][j], &rows[1 + 3 * i + j]);
    }
  }
  // det E along its first row.
  for (int j = 0; j < 3; ++j) {
    const int a = (j + 1) % 3, b = (j + 2) % 3;
    Square S = {};
    AddOuter(e[1][a], e[2][b], 1.0, &S), AddOuter(e[1][b], e[2][a], -1.0, &S);
    AddProduct(Fold(S), e[0][j], &rows[0]);
  }
  Eigen::Matrix<double, 10, 20> C = Eigen::Matrix<double, 10, 20>::Zero();
  for (int r = 0; r < 10; ++r) {
    for (int k = 0; k < 40; ++k) C(r, kCubicIndex.of[k]) += rows[r][k];
  }
  return C;
}

// The 20 monomials at (x, y, z) and their derivatives, for the polishing Gauss-Newton step.
void Monomials(const Eigen::Vector3d& p, Eigen::Matrix<double, 20, 4>* m) {
  double power[3][4];
  for (int v = 0; v < 3; ++v) {
    power[v][0] = 1.0;
    for (int k = 1; k < 4; ++k) power[v][k] = power[v][k - 1] * p(v);
  }
  for (int k = 0; k < 20; ++k) {
    const int a = kCubic[k].x, b = kCubic[k].y, c = kCubic[k].z;
    (*m)(k, 0) = power[0][a] * power[1][b] * power[2][c];
    (*m)(k, 1) = a ? a * power[0][a - 1] * power[1][b] * power[2][c] : 0.0;
    (*m)(k, 2) = b ? b * power[0][a] * power[1][b - 1] * power[2][c] : 0.0;
    (*m)(k, 3) = c ? c * power[0][a] * power[1][b] * power[2][c - 1] : 0.0;
  }
}

// The 10 cubics and their Jacobian at (x, y, z): C [m, dm/dx, dm/dy, dm/dz].
// Only the first column (the cubics) unless `jacobian`.
Eigen::Matrix<double, 10, 4> CubicsAndJacobian(
    const Eigen::Matrix<double, 10, 20, Eigen::RowMajor>& C, const Eigen::Vector3d& p,
    bool jacobian = true) {
  Eigen::Matrix<double, 20, 4> m;
  Monomials(p, &m);
  Eigen::Matrix<double, 10, 4> out = Eigen::Matrix<double, 10, 4>::Zero();
  const int columns = jacobian ? 4 : 1;
  for (int r = 0; r < 10; ++r) {
    for (int k = 0; k < 20; ++k) {
      for (int c = 0; c < columns; ++c) out(r, c) += C(r, k) * m(k, c);
    }
  }
  return out;
}

// Gauss-Newton on the 10 cubics from (x, y, z), where they are not already met to rounding:
// the degree-10 polynomial loses digits when two of its roots are close, the cubics do not.
Eigen::Vector3d Polish(const Eigen::Matrix<double, 10, 20, Eigen::RowMajor>& C, double scale,
                       Eigen::Vector3d p) {
  Eigen::Matrix<double, 10, 4> FJ = CubicsAndJacobian(C, p, false);
  const double size = scale * std::max(1.0, p.cwiseAbs().maxCoeff() * p.squaredNorm());
  double residual = FJ.col(0).squaredNorm();
  if (residual <= kMetToRounding * kMetToRounding * size * size) return p;
  FJ = CubicsAndJacobian(C, p);
  for (int iteration = 0; iteration < 3; ++iteration) {
    const Eigen::Matrix<double, 10, 3> J = FJ.rightCols<3>();
    const Eigen::Vector3d step = (J.transpose() * J).ldlt().solve(-J.transpose() * FJ.col(0));
    if (!step.allFinite()) break;
    const Eigen::Vector3d next = p + step;
    const Eigen::Matrix<double, 10, 4> next_FJ = CubicsAndJacobian(C, next);
    const double next_residual = next_FJ.col(0).squaredNorm();
    if (!(next_residual < residual)) break;
    p = next, FJ = next_FJ, residual = next_residual;
    if (step.norm() <= 1e-14 * (1.0 + p.norm())) break;
  }
  return p;
}

// Gauss-Jordan with partial pivoting on the first ten columns of C: the coefficients of the ten
// eliminated rows on the last ten monomials. False when the elimination is singular.
bool EliminateCubics(Eigen::Matrix<double, 10, 20, Eigen::RowMajor> G, Matrix10d* tail) {
  const double scale = G.cwiseAbs().maxCoeff();
  if (!(scale > 0.0) || !std::isfinite(scale)) return false;
  for (int c = 0; c < 10; ++c) {
    int pivot = c;
    for (int r = c + 1; r < 10; ++r) {
      if (std::abs(G(r, c)) > std::abs(G(pivot, c))) pivot = r;
    }
    if (!(std::abs(G(pivot, c)) > kRankTolerance * scale)) return false;
    if (pivot != c) G.row(pivot).swap(G.row(c));
    G.row(c) /= G(c, c);
    for (int r = 0; r < 10; ++r) {
      if (r != c) G.row(r) -= G(r, c) * G.row(c);
    }
  }
  *tail = G.rightCols<10>();
  return true;
}

// The last 4 columns of Q in A^T = Q R (Householder with column pivoting): a basis of the null
// space of the 5 x 9 A. False when A has rank < 5.
bool NullSpace(Eigen::Matrix<double, 9, 5> At, Eigen::Matrix<double, 9, 4>* null) {
  Eigen::Matrix<double, 9, 5> V = Eigen::Matrix<double, 9, 5>::Zero();
  double beta[5], first = 0.0;
  for (int k = 0; k < 5; ++k) {
    int pivot = k;
    double best = -1.0;
    for (int j = k; j < 5; ++j) {
      const double norm = At.col(j).tail(9 - k).squaredNorm();
      if (norm > best) best = norm, pivot = j;
    }
    At.col(k).swap(At.col(pivot));
    const double norm = std::sqrt(best);
    if (k == 0) first = norm;
    if (!(norm > kRankTolerance * first)) return false;
    const double alpha = At(k, k) > 0.0 ? -norm : norm;
    V.col(k).tail(9 - k) = At.col(k).tail(9 - k);
    V(k, k) -= alpha;
    beta[k] = 2.0 / V.col(k).squaredNorm();
    for (int j = k + 1; j < 5; ++j) {
      At.col(j) -= (beta[k] * V.col(k).dot(At.col(j))) * V.col(k);
    }
  }
  null->setZero();
  for (int c = 0; c < 4; ++c) (*null)(5 + c, c) = 1.0;
  for (int k = 4; k >= 0; --k) {
    for (int c = 0; c < 4; ++c) {
      null->col(c) -= (beta[k] * V.col(k).dot(null->col(c))) * V.col(k);
    }
  }
  return true;
}

// ---- Univariate polynomials in z, coefficients in ascending powers.

template <size_t N, size_t M>
std::array<double, N + M - 1> Times(const std::array<double, N>& a,
                                    const std::array<double, M>& b) {
  std::array<double, N + M - 1> c = {};
  for (size_t i = 0; i < N; ++i) {
    for (size_t j = 0; j < M; ++j) c[i + j] += a[i] * b[j];
  }
  return c;
}

template <size_t N>
std::array<double, N> Minus(std::array<double, N> a, const std::array<double, N>& b) {
  for (size_t i = 0; i < N; ++i) a[i] -= b[i];
  return a;
}

double Horner(const double* p, int degree, double t) {
  double value = p[degree];
  for (int i = degree - 1; i >= 0; --i) value = value * t + p[i];
  return value;
}

// One of the three polynomials x px(z) + y py(z) + p1(z) left when row b, times z, is taken
// from row a of the eliminated system (their leading monomials cancel).
struct LinearInXY {
  std::array<double, 4> px, py;
  std::array<double, 5> p1;
};

LinearInXY Combine(const Matrix10d& tail, int a, int b) {
  // tail(r, m - 10): the coefficient of monomial m in eliminated row r.
  auto A = [&](int m) { return tail(a, m - 10); };
  auto B = [&](int m) { return tail(b, m - 10); };
  LinearInXY out;
  out.px = {A(12), A(11) - B(12), A(10) - B(11), -B(10)};
  out.py = {A(15), A(14) - B(15), A(13) - B(14), -B(13)};
  out.p1 = {A(19), A(18) - B(19), A(17) - B(18), A(16) - B(17), -B(16)};
  return out;
}

// The real roots of a polynomial of degree <= 10 through its Sturm sequence.
class SturmRoots {
 public:
  // p: 11 coefficients, ascending; returns the number of distinct real roots written.
  int Solve(const std::array<double, 11>& p, double* roots) {
    if (!Build(p)) return 0;
    const double bound = RootBound();
    if (!std::isfinite(bound)) return 0;
    struct Interval {
      double lo, hi;
      int changes_lo, changes_hi;
    };
    Interval stack[64];
    int top = 0, found = 0;
    stack[top++] = {-bound, bound, SignChanges(-bound), SignChanges(bound)};
    // Each split halves an interval; the budget stops a pathological sequence from looping.
    // Rounding can make the counts inconsistent: never more roots than the degree.
    for (int budget = 0; top > 0 && budget < 400 && found < degree_[0]; ++budget) {
      const Interval in = stack[--top];
      const int inside = in.changes_lo - in.changes_hi;
      if (inside <= 0) continue;
      if (inside == 1) {
        roots[found++] = Refine(in.lo, in.hi);
        continue;
      }
      if (in.hi - in.lo <= 1e-12 * (1.0 + std::max(std::abs(in.lo), std::abs(in.hi)))) {
        roots[found++] = 0.5 * (in.lo + in.hi);  // a cluster: one root, as it cannot be split
        continue;
      }
      if (top + 2 > 64) break;
      const double mid = 0.5 * (in.lo + in.hi);
      const int changes_mid = SignChanges(mid);
      stack[top++] = {in.lo, mid, in.changes_lo, changes_mid};
      stack[top++] = {mid, in.hi, changes_mid, in.changes_hi};
    }
    return found;
  }

 private:
  // False when p is zero (a continuum of solutions) or constant.
  bool Build(const std::array<double, 11>& p) {
    double scale = 0.0;
    for (double c : p) scale = std::max(scale, std::abs(c));
    if (!(scale > 0.0) || !std::isfinite(scale)) return false;
    degree_[0] = 10;
    while (degree_[0] > 0 && std::abs(p[degree_[0]]) <= 1e-14 * scale) --degree_[0];
    if (degree_[0] == 0) return false;
    for (int i = 0; i <= degree_[0]; ++i) poly_[0][i] = p[i] / scale;
    degree_[1] = degree_[0] - 1;
    for (int i = 1; i <= degree_[0]; ++i) poly_[1][i - 1] = i * poly_[0][i];
    Normalise(1);
    size_ = 2;
    while (degree_[size_ - 1] > 0) {
      // poly_[size_] = -(poly_[size_ - 2] mod poly_[size_ - 1]).
      const int k = size_;
      double r[11];
      const int da = degree_[k - 2], db = degree_[k - 1];
      std::copy(poly_[k - 2], poly_[k - 2] + da + 1, r);
      for (int i = da; i >= db; --i) {
        const double q = r[i] / poly_[k - 1][db];
        for (int j = 0; j <= db; ++j) r[i - db + j] -= q * poly_[k - 1][j];
      }
      int degree = db - 1;
      double size = 0.0;
      for (int i = 0; i <= degree; ++i) size = std::max(size, std::abs(r[i]));
      if (!(size > kZeroRemainder)) break;  // the common factor of p and p' is reached
      while (std::abs(r[degree]) <= 1e-15 * size) --degree;
      for (int i = 0; i <= degree; ++i) poly_[k][i] = -r[i];
      degree_[k] = degree;
      Normalise(k);
      ++size_;
    }
    return true;
  }

  void Normalise(int k) {
    double size = 0.0;
    for (int i = 0; i <= degree_[k]; ++i) size = std::max(size, std::abs(poly_[k][i]));
    for (int i = 0; i <= degree_[k]; ++i) poly_[k][i] /= size;
  }

  int SignChanges(double t) const {
    int changes = 0;
    double last = 0.0;
    for (int k = 0; k < size_; ++k) {
      const double value = Horner(poly_[k], degree_[k], t);
      if (value == 0.0) continue;
      if (last != 0.0 && (value > 0.0) != (last > 0.0)) ++changes;
      last = value;
    }
    return changes;
  }

  // Fujiwara's bound on the moduli of the roots, each term rounded up to a power of two (which
  // spares ten pow calls), widened so that no root sits on it.
  double RootBound() const {
    const int n = degree_[0];
    const double* p = poly_[0];
    int exponent = -1074;
    for (int i = 1; i <= n; ++i) {
      const double ratio = std::abs(p[n - i] / p[n]) / (i == n ? 2.0 : 1.0);
      if (!(ratio > 0.0)) continue;
      int e;
      std::frexp(ratio, &e);  // ratio < 2^e, so ratio^(1/i) < 2^ceil(e / i)
      exponent = std::max(exponent, e >= 0 ? (e + i - 1) / i : -((-e) / i));
    }
    return std::ldexp(2.02, exponent) + 1e-9;
  }

  // The root of p in (lo, hi]: Newton, falling back to bisection when it leaves the bracket.
  double Refine(double lo, double hi) const {
    const int n = degree_[0];
    const double* p = poly_[0];
    const double f_lo = Horner(p, n, lo);
    double x = 0.5 * (lo + hi);
    for (int iteration = 0; iteration < 100; ++iteration) {
      double f = p[n], df = 0.0;
      for (int i = n - 1; i >= 0; --i) df = df * x + f, f = f * x + p[i];
      if (f == 0.0) return x;
      if ((f > 0.0) == (f_lo > 0.0))
        lo = x;
      else
        hi = x;
      double next = x - f / df;
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      const bool converged = std::abs(next - x) <= 1e-15 * (1.0 + std::abs(x));
      x = next;
      if (converged) break;
    }
    return x;
  }

  double poly_[11][11] = {};
  int degree_[11] = {};
  int size_ = 0;
};

}  // namespace

FivePointSolutions SolveFivePoint(const FivePointRows& x1, const FivePointRows& x2) {
  FivePointSolutions out;
  // Row i of A is x2_i (x) x1_i on unit rays, so that A vec_rowmajor(E) = (x2_i^T E x1_i).
  Eigen::Matrix<double, 9, 5> At;
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d a = x1.row(i).normalized(), b = x2.row(i).normalized();
    for (int p = 0; p < 3; ++p) At.block<3, 1>(3 * p, i) = b(p) * a;
  }
  Eigen::Matrix<double, 9, 4> null;
  if (!NullSpace(At, &null)) return out;
  const Eigen::Matrix<double, 10, 20, Eigen::RowMajor> C = CubicConstraints(null);
  const double scale = C.cwiseAbs().maxCoeff();
  Matrix10d tail;
  if (!EliminateCubics(C, &tail) || !tail.allFinite()) return out;

  // [k; l; m] (x, y, 1)^T = 0 has a solution only where the 3 x 3 matrix is singular.
  const LinearInXY k = Combine(tail, 4, 5), l = Combine(tail, 6, 7), m = Combine(tail, 8, 9);
  // det [k; l; m] along the x column, a degree-10 polynomial in z.
  std::array<double, 11> polynomial =
      Minus(Times(k.px, Minus(Times(l.py, m.p1), Times(l.p1, m.py))),
            Times(k.py, Minus(Times(l.px, m.p1), Times(l.p1, m.px))));
  const std::array<double, 11> last = Times(k.p1, Minus(Times(l.px, m.py), Times(l.py, m.px)));
  for (int i = 0; i < 11; ++i) polynomial[i] += last[i];

  double roots[10];
  SturmRoots sturm;
  const int num_roots = sturm.Solve(polynomial, roots);
  for (int r = 0; r < num_roots; ++r) {
    const double z = roots[r];
    Eigen::Matrix3d M;
    for (int row = 0; row < 3; ++row) {
      const LinearInXY& q = row == 0 ? k : row == 1 ? l : m;
      M(row, 0) = Horner(q.px.data(), 3, z);
      M(row, 1) = Horner(q.py.data(), 3, z);
      M(row, 2) = Horner(q.p1.data(), 4, z);
    }
    // (x, y, 1) is M's null vector: the largest cross product of two of its rows.
    Eigen::Vector3d v = M.row(0).cross(M.row(1));
    for (const Eigen::Vector3d& c :
         {Eigen::Vector3d(M.row(0).cross(M.row(2))), Eigen::Vector3d(M.row(1).cross(M.row(2)))}) {
      if (c.squaredNorm() > v.squaredNorm()) v = c;
    }
    if (!(std::abs(v(2)) > 1e-14 * v.norm())) continue;
    const Eigen::Vector3d p = Polish(C, scale, Eigen::Vector3d(v(0) / v(2), v(1) / v(2), z));
    const Eigen::Vector4d coefficients(p(0), p(1), p(2), 1.0);
    const Eigen::Matrix<double, 9, 1> e = null * coefficients;
    if (!e.allFinite()) continue;
    Eigen::Matrix3d E;
    E << e(0), e(1), e(2), e(3), e(4), e(5), e(6), e(7), e(8);
    out.E[out.count++] = E / E.norm();
  }
  return out;
}

std::vector<Eigen::Matrix3d> FivePointEssentials(const Eigen::Ref<const RowMatrixX3d>& x1,
                                                 const Eigen::Ref<const RowMatrixX3d>& x2) {
  if (x1.rows() != 5 || x2.rows() != 5) {
    std::ostringstream out;
    out << "the 5-point solver needs exactly 5 pairs, got " << x1.rows() << " and " << x2.rows();
    ThrowInvalid(out.str());
  }
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d a = x1.row(i).transpose(), b = x2.row(i).transpose();
    if (!(a.allFinite() && b.allFinite() && a.norm() > 0.0 && b.norm() > 0.0)) {
      std::ostringstream out;
      out << "point pair " << i
          << " must be finite and non-zero, got x1 = " << FormatMatrix(a.transpose())
          << ", x2 = " << FormatMatrix(b.transpose());
      ThrowInvalid(out.str());
    }
  }
  const FivePointSolutions solutions = SolveFivePoint(x1, x2);
  return {solutions.E.begin(), solutions.E.begin() + solutions.count};
}

}  // namespace omnipolar
