// IFPM order 1's stencil search: the stencil of least truncation length among the nearest set,
// the least-squares fits over the k nearest and (2D) the other triples of the six nearest
// (doc/methods.md, IFPM).
#include <algorithm>
#include <cmath>
#include <vector>

#include "approx/ifpm_stencils.hpp"
#include "linalg/cholesky.hpp"

namespace ifpm {
namespace {

// choose_lower_truncation's least squares over the k nearest candidates, k = m+1..count, by the
// normal equations M X = N (M = C^T C, N = C^T Q, accumulated one candidate at a time; offsets
// over the farthest candidate's distance): X's gradient rows are E. Every such set holds the
// nearest m, whose C is well-conditioned (cond <= repair_above, the caller's test), and more
// rows only raise C's singular values: M is positive definite, Cholesky solves it. Lowers best
// to the least truncation length found below it, and best_rows to its k. DIM at compile time,
// so that the small loops unroll; the same operations in the same order.
template <std::size_t DIM>
void least_squares_lengths(const ifpm_particles &p, const double *xi, const std::vector<index_t> &candidates,
                           double &best, std::size_t &best_rows) {
  constexpr std::size_t m = DIM + 1, full = (DIM + 1) * (DIM + 2) / 2, quadratics = full - m;
  const double scale = farthest_distance(p, xi, candidates);
  if (!(scale > 0)) return;
  double gram[m * m] = {}, cross[m * quadratics] = {}, factor[m * m], solution[m * quadratics];
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    double o[DIM], row[full];
    for (std::size_t d = 0; d < DIM; ++d) o[d] = (p.positions[candidates[k] * DIM + d] - xi[d]) / scale;
    taylor_row(o, DIM, full, row);
    for (std::size_t a = 0; a < m; ++a) {
      for (std::size_t b = 0; b < m; ++b) gram[a * m + b] += row[a] * row[b];
      for (std::size_t e = 0; e < quadratics; ++e) cross[a * quadratics + e] += row[a] * row[m + e];
    }
    if (k + 1 <= m) continue;
    std::copy(gram, gram + m * m, factor);
    std::copy(cross, cross + m * quadratics, solution);
    if (!cholesky_solve_of<m>(factor, m, solution, quadratics)) continue;
    double sum = 0;
    for (std::size_t c = 1; c < m; ++c)
      for (std::size_t e = 0; e < quadratics; ++e) sum += solution[c * quadratics + e] * solution[c * quadratics + e];
    const double length = scale * std::sqrt(sum);
    if (length < best) {
      best = length;
      best_rows = k + 1;
    }
  }
}

}  // namespace

// Order 1's search for a stencil that extrapolates less than the nearest (doc/methods.md,
// IFPM). The candidates are scratch.nearest, the candidate_count(m) nearest. Writes the stencil
// chosen into scratch.chosen, and its weights into block; returns false (nothing written) when
// none of them has a smaller truncation length than nearest_length. Subsets are tried only
// while the best length exceeds `extrapolating`.
bool choose_lower_truncation(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, double nearest_length, double extrapolating,
                             const RowCheck &check, IfpmScratch &scratch, StencilBlock &block) {
  const std::size_t dim = p.dim, m = dim + 1;
  const std::vector<index_t> &candidates = scratch.nearest;
  const std::size_t count = candidates.size();
  if (count <= m) return false;
  double best = nearest_length;
  std::size_t best_rows = 0;  // least squares over the best_rows nearest, or 0
  index_t best_subset[4] = {};
  bool subset_found = false;

  // Least squares over the k nearest, k = m+1..count (see least_squares_lengths).
  if (dim == 2)
    least_squares_lengths<2>(p, xi, candidates, best, best_rows);
  else if (dim == 3)
    least_squares_lengths<3>(p, xi, candidates, best, best_rows);
  else
    least_squares_lengths<1>(p, xi, candidates, best, best_rows);

  // 2D, where least squares still extrapolates by twice the threshold (the corner of a domain):
  // the other three-point subsets of the six nearest, each an exact fit. They take the graded
  // nodes' corners from 0.308 to 0.297 (at 3 times the threshold they are not tried there); on
  // 10^5 random points they are tried at 22% of the particles searched (57% at once the
  // threshold) and change the gradient's mean square error by less than 1%. Not in 3D: the 69
  // subsets of the eight nearest doubled init's time there and left that error as it was (6.2e-4).
  std::vector<index_t> &subset = scratch.chosen;
  if (dim == 2 && best > 2 * extrapolating) {
    const std::size_t pool = std::min(count, 2 * m);
    std::size_t pick[4];
    for (std::size_t k = 0; k < m; ++k) pick[k] = k;
    while (true) {
      std::size_t k = m;  // next combination in lexicographic order
      while (k > 0 && pick[k - 1] == pool - m + (k - 1)) --k;
      if (k == 0) break;
      ++pick[k - 1];
      for (std::size_t j = k; j < m; ++j) pick[j] = pick[j - 1] + 1;
      subset.assign(m, 0);
      for (std::size_t j = 0; j < m; ++j) subset[j] = candidates[pick[j]];
      const double scale = fill_system(p, xi, subset, m, m, scratch.chosen_system.data());
      if (!(scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data()) <=
            repair_above))
        continue;
      const double length =
          truncation_length(p, xi, subset.data(), m, scratch.chosen_inverse.data(), m, scale);
      if (length < best) {
        best = length;
        best_rows = 0;
        subset_found = true;
        std::copy(subset.begin(), subset.end(), best_subset);
      }
    }
  }

  if (best_rows > 0) {
    subset.assign(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(best_rows));
    const double fit_scale = fill_system(p, xi, subset, best_rows, m, scratch.chosen_system.data());
    if (scratch.solver.pseudo_inverse(scratch.chosen_system.data(), best_rows, fallback_cond,
                                      scratch.chosen_inverse.data()) != m)
      return false;
    return append_resolved(block, subset, scratch.chosen_inverse.data(), best_rows, m, dim, fit_scale, check);
  }
  if (!subset_found) return false;
  subset.assign(best_subset, best_subset + m);
  const double fit_scale = fill_system(p, xi, subset, m, m, scratch.chosen_system.data());
  scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data());
  return append_resolved(block, subset, scratch.chosen_inverse.data(), m, m, dim, fit_scale, check);
}

}  // namespace ifpm
