#include "linalg/local_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "core/simd.hpp"
#include "linalg/small_lu.hpp"

#if IFPM_HAVE_AVX2_BUILD
#include <immintrin.h>
#endif

namespace ifpm {
namespace {

// The 1-norm (largest column sum of |a|) of an M x M matrix, the columns summed side by side
// row after row (a loop that vectorises), each from row 0 down.
template <std::size_t M>
double norm1_fixed(const double *a) {
  double column[M] = {};
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) column[c] += std::fabs(a[r * M + c]);
  double largest = 0;
  for (std::size_t c = 0; c < M; ++c) largest = std::max(largest, column[c]);
  return largest;
}

// 2^-e with value = m 2^e, m in [0.5, 1) (frexp's e): multiplying by it is exact. 1 for a zero
// value. Read from the exponent bits for normal numbers (frexp and ldexp were a tenth of a 1D
// plan's instructions), through frexp/ldexp otherwise.
double power_of_two_scale(double value) {
  if (!(value > 0)) return 1.0;
  std::uint64_t bits = 0;
  std::memcpy(&bits, &value, sizeof bits);
  const int biased = static_cast<int>(bits >> 52) & 0x7ff;  // value > 0: no sign bit
  const int scale_biased = 2045 - biased;                   // 1023 - (biased - 1022)
  if (biased == 0 || biased == 0x7ff || scale_biased <= 0 || scale_biased >= 0x7ff) {
    int exponent = 0;
    std::frexp(value, &exponent);
    return std::ldexp(1.0, -exponent);
  }
  bits = static_cast<std::uint64_t>(scale_biased) << 52;
  double scale = 0;
  std::memcpy(&scale, &bits, sizeof scale);
  return scale;
}

// Column scales of a rows x cols row-major matrix; false if a column is all zero.
bool column_scales(const double *a, std::size_t rows, std::size_t cols, double *scale) {
  for (std::size_t c = 0; c < cols; ++c) {
    double largest = 0;
    for (std::size_t r = 0; r < rows; ++r) largest = std::max(largest, std::fabs(a[r * cols + c]));
    if (!(largest > 0)) return false;
    scale[c] = power_of_two_scale(largest);
  }
  return true;
}

}  // namespace

// One-sided (Hestenes) Jacobi SVD of the rows x m matrix in u_: on return u_ holds U (columns
// of unit length, or zero), v_ the m x m V and s_ the singular values in decreasing order.
// Written here rather than taken from GSL because gsl_linalg_SV_decomp and _jacobi call GSL's
// error handler (abort, by default, in the caller's program) when they do not converge, which
// the fuzzer provoked with finite input; with at most 10 columns a bounded number of sweeps
// always ends, and after them the result is used as it is.
template <std::size_t M>
void LocalSolver::jacobi_svd_of(std::size_t rows) {
  const std::size_t m = M > 0 ? M : m_;
  std::fill(v_.begin(), v_.end(), 0.0);
  for (std::size_t k = 0; k < m; ++k) v_[k * m + k] = 1.0;
  const double eps = std::numeric_limits<double>::epsilon();
  for (int sweep = 0; sweep < 64; ++sweep) {
    bool rotated = false;
    for (std::size_t p = 0; p + 1 < m; ++p)
      for (std::size_t q = p + 1; q < m; ++q) {
        double alpha = 0, beta = 0, gamma = 0;
        for (std::size_t r = 0; r < rows; ++r) {
          const double up = u_[r * m + p], uq = u_[r * m + q];
          alpha += up * up;
          beta += uq * uq;
          gamma += up * uq;
        }
        if (!(std::fabs(gamma) > eps * std::sqrt(alpha) * std::sqrt(beta))) continue;
        rotated = true;
        const double zeta = (beta - alpha) / (2.0 * gamma);
        const double t =
            (zeta >= 0 ? 1.0 : -1.0) /
            (std::fabs(zeta) + (std::fabs(zeta) < 1e150 ? std::sqrt(1.0 + zeta * zeta) : std::fabs(zeta)));
        const double c = 1.0 / std::sqrt(1.0 + t * t), s = c * t;
        for (std::size_t r = 0; r < rows; ++r) {
          const double up = u_[r * m + p], uq = u_[r * m + q];
          u_[r * m + p] = c * up - s * uq;
          u_[r * m + q] = s * up + c * uq;
        }
        for (std::size_t r = 0; r < m; ++r) {
          const double vp = v_[r * m + p], vq = v_[r * m + q];
          v_[r * m + p] = c * vp - s * vq;
          v_[r * m + q] = s * vp + c * vq;
        }
      }
    if (!rotated) break;
  }
  for (std::size_t k = 0; k < m; ++k) {
    double norm = 0;
    for (std::size_t r = 0; r < rows; ++r) norm += u_[r * m + k] * u_[r * m + k];
    s_[k] = std::sqrt(norm);
    if (s_[k] > 0)
      for (std::size_t r = 0; r < rows; ++r) u_[r * m + k] /= s_[k];
  }
  // Sort by decreasing singular value (selection sort: m <= 10), permuting U's and V's columns.
  for (std::size_t k = 0; k < m; ++k) {
    std::size_t largest = k;
    for (std::size_t j = k + 1; j < m; ++j)
      if (s_[j] > s_[largest]) largest = j;
    if (largest == k) continue;
    std::swap(s_[k], s_[largest]);
    for (std::size_t r = 0; r < rows; ++r) std::swap(u_[r * m + k], u_[r * m + largest]);
    for (std::size_t r = 0; r < m; ++r) std::swap(v_[r * m + k], v_[r * m + largest]);
  }
}

// The sizes the methods solve: dim + 1 unknowns at order 1, (dim + 1)(dim + 2) / 2 at order 2.
// With m at run time the SVD's loops weighed on IFPM's init (doc/benchmarks.md); the unrolled
// ones do the same operations in the same order.
void LocalSolver::jacobi_svd(std::size_t rows) {
  switch (m_) {
    case 2: return jacobi_svd_of<2>(rows);
    case 3: return jacobi_svd_of<3>(rows);
    case 4: return jacobi_svd_of<4>(rows);
    case 6: return jacobi_svd_of<6>(rows);
    case 10: return jacobi_svd_of<10>(rows);
    default: return jacobi_svd_of<0>(rows);
  }
}

LocalSolver::LocalSolver(std::size_t m, std::size_t max_rows, std::size_t gradient_columns)
    : m_(m),
      max_rows_(std::max(m, max_rows)),
      hessian_first_(1 + std::min(gradient_columns, m - 1)),
      u_(max_rows_ * m),
      v_(m * m),
      s_(m),
      row_scale_(m),
      column_scale_(m) {}

namespace {

// LocalSolver::invert for a fixed order M, so that the compiler unrolls these tiny loops. Its
// work arrays are local: the compiler then knows they overlap nothing (the members they were
// before made it reload every entry after every store).
template <std::size_t M>
double invert_fixed(const double *matrix, double *inverse) {
  const double infinity = std::numeric_limits<double>::infinity();
  double lu[M * M], solution[M * M], row_scale[M], column_scale[M];
  std::size_t permutation[M];
  for (std::size_t e = 0; e < M * M; ++e)
    if (!std::isfinite(matrix[e])) return infinity;
  for (std::size_t r = 0; r < M; ++r) {
    double largest = 0;
    for (std::size_t c = 0; c < M; ++c) largest = std::max(largest, std::fabs(matrix[r * M + c]));
    if (!(largest > 0)) return infinity;  // a zero row
    row_scale[r] = power_of_two_scale(largest);
    for (std::size_t c = 0; c < M; ++c) lu[r * M + c] = matrix[r * M + c] * row_scale[r];
  }
  if (!column_scales(lu, M, M, column_scale)) return infinity;
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) lu[r * M + c] *= column_scale[c];
  const double norm = norm1_fixed<M>(lu);
  // A pivot below eps * ||A|| means the matrix is singular to working precision: stop before
  // dividing by it.
  const double tiny = std::numeric_limits<double>::epsilon() * norm;
  if (!lu_factorise(lu, M, permutation, tiny)) return infinity;
  // The inverse from the factors P A' = L U: lu_solve's substitutions for the M unit vectors,
  // done for all of them at once (row r of the solution holds its entry of every column), so
  // that each step is one row operation the compiler vectorises. Every column sees the same
  // operations in the same order as a solve of its own, so the inverse is the same to the bit.
  for (std::size_t r = 0; r < M; ++r) {  // L Y = P I
    double y[M];
    for (std::size_t k = 0; k < M; ++k) y[k] = permutation[r] == k ? 1.0 : 0.0;
    for (std::size_t c = 0; c < r; ++c) {
      const double factor = lu[r * M + c];
      for (std::size_t k = 0; k < M; ++k) y[k] -= factor * solution[c * M + k];
    }
    for (std::size_t k = 0; k < M; ++k) solution[r * M + k] = y[k];
  }
  for (std::size_t r = M; r-- > 0;) {  // U X = Y, X in place of Y
    double x[M];
    for (std::size_t k = 0; k < M; ++k) x[k] = solution[r * M + k];
    for (std::size_t c = r + 1; c < M; ++c) {
      const double factor = lu[r * M + c];
      for (std::size_t k = 0; k < M; ++k) x[k] -= factor * solution[c * M + k];
    }
    const double pivot = lu[r * M + r];
    for (std::size_t k = 0; k < M; ++k) solution[r * M + k] = x[k] / pivot;
  }
  const double cond = norm * norm1_fixed<M>(solution);
  if (!std::isfinite(cond)) return infinity;
  for (std::size_t r = 0; r < M; ++r)  // A^-1 = C A'^-1 R
    for (std::size_t c = 0; c < M; ++c)
      inverse[r * M + c] = column_scale[r] * solution[r * M + c] * row_scale[c];
  return cond;
}

#if IFPM_HAVE_AVX2_BUILD
using double_lanes = double __attribute__((vector_size(32)));
using mask_lanes = long long __attribute__((vector_size(32)));

// power_of_two_scale of each lane: from the exponent bits where every lane is a normal number
// with a representable reciprocal power, else lane by lane.
__attribute__((target("avx2"))) inline double_lanes power_of_two_scale_lanes(double_lanes value) {
  const mask_lanes bits = reinterpret_cast<mask_lanes>(value);
  const mask_lanes biased = (bits >> 52) & 0x7ff, scale_biased = 2045 - biased;
  const mask_lanes fast = (value > 0.0) & (biased != 0) & (biased != 0x7ff) & (scale_biased > 0) & (scale_biased < 0x7ff);
  if (_mm256_movemask_pd(reinterpret_cast<__m256d>(fast)) == 0xf) return reinterpret_cast<double_lanes>(scale_biased << 52);
  double_lanes scale;
  for (int l = 0; l < 4; ++l) scale[l] = power_of_two_scale(value[l]);
  return scale;
}

__attribute__((target("avx2"))) inline double_lanes fabs_lanes(double_lanes v) {
  return reinterpret_cast<double_lanes>(_mm256_andnot_pd(_mm256_set1_pd(-0.0), reinterpret_cast<__m256d>(v)));
}

// std::max(a, b) lane by lane: b where a < b, else a (its operands here are never NaN).
__attribute__((target("avx2"))) inline double_lanes max_lanes(double_lanes a, double_lanes b) { return a < b ? b : a; }

// invert_fixed for `count` <= 4 systems at once, one per lane of every step (lanes past count
// repeat system 0 and are not written): each lane does invert_fixed's operations in its order,
// pivots chosen and rows swapped lane by lane, so every inverse and condition number is the
// same bits as invert_fixed's. A lane that fails a test invert_fixed returns at goes on with
// harmless numbers (a divisor of 1) and reports +Inf, its inverse not written. The M <= 4
// systems of order 1 leave most of a 256-bit register idle one at a time, and the chain of
// divisions of one system kept the core waiting (doc/benchmarks.md, "Init's kernels and
// systems in lanes").
// Order 2's systems (6 and 10 unknowns) go four at a time too: a flow builds them every step.
template <std::size_t M>
__attribute__((target("avx2"))) void invert_four(std::size_t count, const double *const *matrices,
                                                 double *const *inverses, double *conds) {
  const double infinity = std::numeric_limits<double>::infinity();
  const double_lanes zero = {}, one = zero + 1.0;
  double_lanes lu[M][M], solution[M][M], row_scale[M], column_scale[M], permutation[M];
  mask_lanes ok = zero == zero;  // every lane
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c)
      for (std::size_t l = 0; l < 4; ++l) lu[r][c][l] = matrices[l < count ? l : 0][r * M + c];
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) ok &= (lu[r][c] - lu[r][c]) == zero;  // finite
  for (std::size_t r = 0; r < M; ++r) {
    double_lanes largest = zero;
    for (std::size_t c = 0; c < M; ++c) largest = max_lanes(largest, fabs_lanes(lu[r][c]));
    ok &= largest > 0.0;  // not a zero row
    row_scale[r] = power_of_two_scale_lanes(ok ? largest : one);
    for (std::size_t c = 0; c < M; ++c) lu[r][c] = lu[r][c] * row_scale[r];
  }
  for (std::size_t c = 0; c < M; ++c) {  // column_scales
    double_lanes largest = zero;
    for (std::size_t r = 0; r < M; ++r) largest = max_lanes(largest, fabs_lanes(lu[r][c]));
    ok &= largest > 0.0;
    column_scale[c] = power_of_two_scale_lanes(ok ? largest : one);
  }
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) lu[r][c] *= column_scale[c];
  double_lanes column_sum[M] = {}, norm = zero;  // norm1_fixed
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) column_sum[c] += fabs_lanes(lu[r][c]);
  for (std::size_t c = 0; c < M; ++c) norm = max_lanes(norm, column_sum[c]);
  const double_lanes tiny = std::numeric_limits<double>::epsilon() * norm;
  for (std::size_t r = 0; r < M; ++r) permutation[r] = zero + static_cast<double>(r);
  for (std::size_t k = 0; k < M; ++k) {  // lu_factorise
    double_lanes pivot_size = fabs_lanes(lu[k][k]), pivot_row = zero + static_cast<double>(k);
    for (std::size_t r = k + 1; r < M; ++r) {
      const mask_lanes larger = fabs_lanes(lu[r][k]) > pivot_size;
      pivot_size = larger ? fabs_lanes(lu[r][k]) : pivot_size;
      pivot_row = larger ? zero + static_cast<double>(r) : pivot_row;
    }
    ok &= pivot_size > tiny;
    for (std::size_t r = k + 1; r < M; ++r) {  // rows k and the pivot's swapped where they differ
      const mask_lanes swap = pivot_row == static_cast<double>(r);
      for (std::size_t c = 0; c < M; ++c) {
        const double_lanes row_k = lu[k][c];
        lu[k][c] = swap ? lu[r][c] : row_k;
        lu[r][c] = swap ? row_k : lu[r][c];
      }
      const double_lanes entry_k = permutation[k];
      permutation[k] = swap ? permutation[r] : entry_k;
      permutation[r] = swap ? entry_k : permutation[r];
    }
    const double_lanes pivot = ok ? lu[k][k] : one;
    for (std::size_t r = k + 1; r < M; ++r) {
      const double_lanes factor = lu[r][k] = lu[r][k] / pivot;
      for (std::size_t c = k + 1; c < M; ++c) lu[r][c] -= factor * lu[k][c];
    }
  }
  for (std::size_t r = 0; r < M; ++r) {  // L Y = P I
    double_lanes y[M];
    for (std::size_t k = 0; k < M; ++k) y[k] = permutation[r] == static_cast<double>(k) ? one : zero;
    for (std::size_t c = 0; c < r; ++c)
      for (std::size_t k = 0; k < M; ++k) y[k] -= lu[r][c] * solution[c][k];
    for (std::size_t k = 0; k < M; ++k) solution[r][k] = y[k];
  }
  for (std::size_t r = M; r-- > 0;) {  // U X = Y, X in place of Y
    double_lanes x[M];
    for (std::size_t k = 0; k < M; ++k) x[k] = solution[r][k];
    for (std::size_t c = r + 1; c < M; ++c)
      for (std::size_t k = 0; k < M; ++k) x[k] -= lu[r][c] * solution[c][k];
    const double_lanes pivot = ok ? lu[r][r] : one;
    for (std::size_t k = 0; k < M; ++k) solution[r][k] = x[k] / pivot;
  }
  double_lanes solution_sum[M] = {}, solution_norm = zero;
  for (std::size_t r = 0; r < M; ++r)
    for (std::size_t c = 0; c < M; ++c) solution_sum[c] += fabs_lanes(solution[r][c]);
  for (std::size_t c = 0; c < M; ++c) solution_norm = max_lanes(solution_norm, solution_sum[c]);
  const double_lanes cond = norm * solution_norm;
  ok &= (cond - cond) == zero;  // finite
  for (std::size_t l = 0; l < count; ++l) {
    conds[l] = ok[l] ? cond[l] : infinity;
    if (!ok[l]) continue;
    for (std::size_t r = 0; r < M; ++r)  // A^-1 = C A'^-1 R
      for (std::size_t c = 0; c < M; ++c)
        inverses[l][r * M + c] = column_scale[r][l] * solution[r][c][l] * row_scale[c][l];
  }
}
#endif

}  // namespace

void LocalSolver::invert_several(std::size_t count, const double *const *matrices, double *const *inverses,
                                 double *conds) {
#if IFPM_HAVE_AVX2_BUILD
  if (count > 1 && use_avx2()) {
    switch (m_) {
      case 2: return invert_four<2>(count, matrices, inverses, conds);
      case 3: return invert_four<3>(count, matrices, inverses, conds);
      case 4: return invert_four<4>(count, matrices, inverses, conds);
      case 6: return invert_four<6>(count, matrices, inverses, conds);    // order 2 in 2D
      case 10: return invert_four<10>(count, matrices, inverses, conds);  // order 2 in 3D
      default: break;
    }
  }
#endif
  for (std::size_t i = 0; i < count; ++i) conds[i] = invert(matrices[i], inverses[i]);
}

double LocalSolver::invert(const double *matrix, double *inverse) {
  switch (m_) {  // 1..4 (order 1), 3, 6, 10 (order 2)
    case 1: return invert_fixed<1>(matrix, inverse);
    case 2: return invert_fixed<2>(matrix, inverse);
    case 3: return invert_fixed<3>(matrix, inverse);
    case 4: return invert_fixed<4>(matrix, inverse);
    case 6: return invert_fixed<6>(matrix, inverse);
    default: return invert_fixed<10>(matrix, inverse);
  }
}

std::size_t LocalSolver::pseudo_inverse(const double *matrix, std::size_t rows, double cond_max,
                                        double *pinv) {
  std::fill(pinv, pinv + m_ * rows, 0.0);
  if (rows < m_ || rows > max_rows_) return 0;
  for (std::size_t e = 0; e < rows * m_; ++e)
    if (!std::isfinite(matrix[e])) return 0;
  // Rows, then columns, scaled by powers of two: a row of small but exact equations (FPM's
  // derivative rows far out in the kernel) must not pass for a small singular value. Rows or
  // columns that are all zero keep scale 1: they are simply rank the SVD drops.
  row_scale_.resize(std::max(row_scale_.size(), rows));
  for (std::size_t r = 0; r < rows; ++r) {
    double largest = 0;
    for (std::size_t c = 0; c < m_; ++c) largest = std::max(largest, std::fabs(matrix[r * m_ + c]));
    row_scale_[r] = power_of_two_scale(largest);
    for (std::size_t c = 0; c < m_; ++c) u_[r * m_ + c] = matrix[r * m_ + c] * row_scale_[r];
  }
  // Column 0 (the value) gets its own scale, the gradient columns one common scale (and the
  // Hessian's columns another): where the system is rank-deficient the minimum-norm answer is
  // then the physically isotropic one (no gradient across a line of particles), not one
  // favouring a direction.
  double largest_value = 0, largest_gradient = 0, largest_hessian = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    largest_value = std::max(largest_value, std::fabs(u_[r * m_]));
    for (std::size_t c = 1; c < hessian_first_; ++c)
      largest_gradient = std::max(largest_gradient, std::fabs(u_[r * m_ + c]));
    for (std::size_t c = hessian_first_; c < m_; ++c)
      largest_hessian = std::max(largest_hessian, std::fabs(u_[r * m_ + c]));
  }
  column_scale_[0] = power_of_two_scale(largest_value);
  for (std::size_t c = 1; c < hessian_first_; ++c) column_scale_[c] = power_of_two_scale(largest_gradient);
  for (std::size_t c = hessian_first_; c < m_; ++c) column_scale_[c] = power_of_two_scale(largest_hessian);
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t c = 0; c < m_; ++c) u_[r * m_ + c] *= column_scale_[c];
  jacobi_svd(rows);
  const double s_max = s_[0];  // singular values come sorted, largest first
  if (!(s_max > 0) || !std::isfinite(s_max)) return 0;
  const double cutoff = s_max / cond_max;
  std::size_t rank = 0;
  for (std::size_t k = 0; k < m_; ++k) {
    if (!(s_[k] > cutoff)) break;
    ++rank;
    // pinv += C v_k (1/s_k) u_k^T R
    for (std::size_t a = 0; a < m_; ++a) {
      const double scale = column_scale_[a] * v_[a * m_ + k] / s_[k];
      for (std::size_t r = 0; r < rows; ++r) pinv[a * rows + r] += scale * u_[r * m_ + k] * row_scale_[r];
    }
  }
  return rank;
}

}  // namespace ifpm
