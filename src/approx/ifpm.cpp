// IFPM, the paper's eq. (11)/(12): with K and D invertible, FPM's K D C c = K D F reduces to
// C c = F over the dim+1 nearest particles other than x_i,
//   C = [1, (x_j - x_i)/L],  c = [f_i, L grad f_i],  L = distance to the farthest of them,
// so value and gradient are those of the affine function through the stencil (extrapolated
// at a boundary, where all neighbours lie on one side). Volumes and kernel play no part.
//
// The paper's "C is always invertible" is false: C is singular when two stencil points
// coincide or the stencil is collinear (2D) or coplanar (3D), and ill-conditioned near that.
// When cond_1(C) > STENCIL_COND (default 100: a near-collinear stencil amplifies rounding and
// truncation errors by cond) the particle is repaired (STENCIL_REPAIRED):
//  1. least squares over its 4(dim+1) (at least 12) nearest particles, when they span the space;
//  2. otherwise (they lie on a line, a plane, a cluster) the nearest affinely independent set,
//     walking further along the (distance, index)-ordered nearest-neighbour list;
//  3. otherwise the truncated least-squares fit of 1 (ILL_CONDITIONED | REDUCED_ORDER: only the
//     gradient along the particles is recovered; with no direction at all, f_i and gradient 0).
// The weights reproduce constants, so apply uses them on f_j - f_i (see method.hpp).
//
// Order 1, 2D and 3D: the stencil that extrapolates least. On a quadratic with Hessian H a
// first-order fit's gradient errs by E h (h: H's upper triangle, E: the fit's gradient applied
// to the quadratic monomials of the offsets), so |E| (truncation_length(), a length) measures
// how far the fit extrapolates: 0 for a nearest pair on each side in 1D, 0.71 spacings for a 2D
// grid's interior nearest triple, 1 for a 3D grid's, and more where the nearest set lies to one
// side of x_i. That is common in a graded mesh (three of a node's six nearly equidistant
// neighbours, picked by slight differences in distance, are often on one side) and at every
// boundary. When |E| of the nearest set exceeds search_above times the nearest distance (and
// cond <= STENCIL_COND), the stencil of least |E| is taken among the nearest set, the
// least-squares fits over the k nearest, k = dim+2 .. 4(dim+1) (at least 12), and in 2D, where
// those still extrapolate by twice the threshold, the other triples of the six nearest (exact
// fits, cond <= STENCIL_COND). The flag stays OK: the nearest set was not degenerate.
// Measured on the graded nodes of tests/data/plate_with_hole.nodes (5270, spacing 0.0016 to
// 0.041, f = sin 3x cos 2y; gradient error rms / max): the nearest set 0.0493 / 0.623;
// STENCIL_COND 10 0.0419 / 0.383 and 3 0.0207 / 0.383 (least squares over the 12 nearest
// nearly everywhere, one-sided at the edges); in a numpy prototype the best triple of the 12
// nearest alone 0.026 / 0.297; this search 0.0117 / 0.297 (at the plate's corners; 0.119
// elsewhere). On 10^5 random points the gradient's mean square error goes from 3.6e-4 to
// 1.8e-5 (2D) and from 1.4e-2 to 6.2e-4 (3D), for an init about 4.7 (2D) and 5.3 (3D) times
// longer (doc/stability.md). Grids keep their stencils bit for bit but at their corners; 1D
// and targets that are no particles keep the nearest set.
//
// At a target y that is no particle there is no f(y) to take out of the fit: C = [1, x_j - y]
// over the dim+1 nearest sources determines value and gradient, with the same repairs, and the
// weights are stored for f_j - f_ref, ref the nearest source.
//
// Order 2 (IFPM_PARAM_ORDER = 2): the quadratic Taylor fit through the m = (dim+1)(dim+2)/2
// (3, 6, 10) nearest other particles, the smallest set that determines it,
//   C = [1, o, o_a o_b (a < b), o_a^2 / 2],  o = (x_j - x_i)/L,  c = [f_i, L grad f_i, L^2 H_ab],
// f_i an unknown as at order 1. Where the m-th nearest ties with the next ones (a lattice: a
// 1D grid's 3 nearest take one of the two second neighbours, a 2D grid node's 6 nearest 2 of the
// 4 diagonal neighbours, a 3D node's 10 nearest 4 of 12), the whole shell of equidistant
// candidates joins the stencil, which stays symmetric and independent of how the particles are
// numbered (the index would otherwise pick, one-sided, and in 2D often two opposite diagonals,
// six points on one conic, which make C singular): the average of the exact fits over the
// choices of the shell's points (1D: 2, 2D: 6, of which the 4 regular ones are averaged), or
// for more choices (3D: 495) the least-squares fit over the shell. A grid's interior Hessian then
// converges at second order instead of first, and in 1D and 2D the gradient of the averaged
// fits is as accurate as order 1's central differences (accuracy_cost: gradient MSE o2/o1 1.01
// on the 1D grid of 10^5 + 1 points, 1.04 on the 2D grid of 10^4, against 1 and 4.0 before).
//
// cond of the scaled system does not see every bad stencil: the Hessian rows of the weights carry
// 1/L^2, and random points on a line often have their three nearest others all within a small
// fraction of the spacing (at 10^5 points two come within 1e-5 spacings), a well-conditioned
// scaled system whose Hessian amplifies the rounding of f by (spacing / L)^2. So the nearest
// set must also pass hessian_gain(): its Hessian rows' 1-norm in units of the distance to the
// 4m-th nearest candidate (a local spacing), below hessian_gain_limit. Repairs (STENCIL_REPAIRED):
//  1. the least-squares fit over the k nearest candidates, for the smallest k (cutting no shell)
//     whose fit passes cond <= STENCIL_COND and the gain limit: the nearest points that do, so
//     that a smooth field's truncation error grows least;
//  2. the least-squares fit over all 4m candidates (as long as they determine a quadratic);
//  3. the nearest unisolvent set (greedy: a candidate is taken when its row of C is independent
//     of the rows taken, nearest first);
//  4. the truncated fit (ILL_CONDITIONED | REDUCED_ORDER).
// Measured on x^2 (accuracy_cost --check, 1D random, 10^3 + 1 / 10^4 + 1 / 10^5 + 1 points):
// the largest Hessian error went from 1.8e-7 / 1.1e-5 / 4.5e-3, with nothing flagged, to
// 1.2e-9 / 1.3e-7 / 3.8e-5 (allowed: 1e-9 relative plus 100 eps max|f| / spacing^2, 2.4e-8 /
// 2.2e-6 / 2.2e-4; doc/stability.md).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx/ifpm_reach.hpp"
#include "approx/method.hpp"
#include "approx/row_resolution.hpp"
#include "linalg/local_solver.hpp"

namespace {

using ifpm::index_t;

// Relative distance from the affine hull of the points taken so far below which a candidate
// is treated as lying on it.
constexpr double independence_tolerance = 1e-2;

// How far the search and the repairs read (ifpm_reach.hpp, which libifpm_mpi's halos read too).
using ifpm::candidate_count;
constexpr bool reach_counts_plan_components() {
  for (std::size_t dim = 1; dim <= 3; ++dim)
    for (int order = 1; order <= 2; ++order)
      if (ifpm::ifpm_unknowns(dim, order) != ifpm::plan_components(dim, static_cast<std::size_t>(order)))
        return false;
  return true;
}
static_assert(reach_counts_plan_components(), "ifpm_reach.hpp's unknowns are the plan's components");

// Order 1 looks for a stencil that extrapolates less than the nearest dim+1 when the nearest
// set's truncation length (truncation_length()) exceeds this many times the distance to the
// nearest particle: just above a uniform grid's interior nearest set (0 in 1D, 1/sqrt 2 in 2D,
// 1 in 3D), so that grids keep the paper's stencil bit for bit.
// 1D keeps the two nearest (the paper's Tables 1-2 and 4, which tests pin stencil by stencil).
constexpr double search_above[3] = {std::numeric_limits<double>::infinity(), 0.75, 1.05};

// Scratch of one block, sized once.
struct IfpmScratch {
  IfpmScratch(std::size_t m, std::size_t dim)
      : solver(m, std::max(candidate_count(m), m), dim),
        system(std::max(candidate_count(m), m) * m),
        inverse(std::max(candidate_count(m), m) * m),
        chosen_system(std::max(candidate_count(m), m) * m),
        chosen_inverse(std::max(candidate_count(m), m) * m) {}
  ifpm::LocalSolver solver;
  std::vector<index_t> nearest, chosen_from, chosen;
  // system/inverse hold the least-squares fit of repair 1, which repair 2 must not overwrite:
  // it is the last resort when repair 2 finds nothing.
  std::vector<double> dist2, system, inverse, chosen_system, chosen_inverse;
  // The target's largest query so far (see ifpm_build_block's nearest).
  ifpm::IndexList queried;
  std::vector<double> queried_dist2;
  std::size_t queried_k = 0;
};

// Row of C at offset o (already divided by the scale): [1, o] at order 1, [1, o, P2(o)] at
// order 2 with P2 = o_a o_b (a < b) and o_a^2 / 2 (a = b), upper triangle row by row.
// Inlined, so that where dim is known at compile time its loops unroll.
[[gnu::always_inline]] inline void taylor_row(const double *o, std::size_t dim, std::size_t m, double *row) {
  row[0] = 1.0;
  for (std::size_t d = 0; d < dim; ++d) row[1 + d] = o[d];
  if (m == dim + 1) return;
  for (std::size_t a = 0, e = 1 + dim; a < dim; ++a)
    for (std::size_t b = a; b < dim; ++b, ++e) row[e] = a == b ? 0.5 * o[a] * o[a] : o[a] * o[b];
}

// Distance from xi to the farthest of the points (0 if all coincide with xi).
double farthest_distance(const ifpm_particles &p, const double *xi, const std::vector<index_t> &points) {
  const std::size_t dim = p.dim;
  double farthest = 0;
  for (index_t j : points) {
    double r2 = 0;
    for (std::size_t d = 0; d < dim; ++d) {
      const double r = p.positions[j * dim + d] - xi[d];
      r2 += r * r;
    }
    farthest = std::max(farthest, std::sqrt(r2));
  }
  return farthest;
}

// Distance from xi to the nearest of the points (which are sorted by distance).
double nearest_distance(const ifpm_particles &p, const double *xi, const std::vector<index_t> &points) {
  double r2 = 0;
  for (std::size_t d = 0; d < p.dim; ++d) {
    const double r = p.positions[points[0] * p.dim + d] - xi[d];
    r2 += r * r;
  }
  return std::sqrt(r2);
}

// Rows [1, (x_j - x_i)/scale] (order 2: and the quadratic terms, taylor_row()) for the stencil
// points; returns the scale (largest distance, 1 if all coincide with x_i).
double fill_system(const ifpm_particles &p, const double *xi, const std::vector<index_t> &stencil,
                   std::size_t rows, std::size_t m, double *system) {
  const std::size_t dim = p.dim;
  double scale = farthest_distance(p, xi, stencil);
  if (!(scale > 0)) scale = 1.0;
  std::fill(system, system + rows * m, 0.0);
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    if (m == dim + 1) {
      system[s * m] = 1.0;
      for (std::size_t d = 0; d < dim; ++d)
        system[s * m + 1 + d] = (p.positions[stencil[s] * dim + d] - xi[d]) / scale;
    } else {
      double o[3];
      for (std::size_t d = 0; d < dim; ++d) o[d] = (p.positions[stencil[s] * dim + d] - xi[d]) / scale;
      taylor_row(o, dim, m, &system[s * m]);
    }
  }
  return scale;
}

// Weights of the solution c = S F where S (m x columns) is the inverse or pseudo-inverse, and
// the row's weight bound. The gradient rows carry 1/scale back out, the Hessian rows (order 2)
// 1/scale^2. Returns the row's sums (RowSums).
ifpm::RowSums append_weights(ifpm::StencilBlock &block, const std::vector<index_t> &stencil, const double *solution,
                             std::size_t columns, std::size_t m, std::size_t dim, double scale) {
  const double square = scale * scale;
  ifpm::RowMagnitudes magnitudes(m);
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    double *w = block.append(stencil[s]);
    w[0] = solution[s];
    for (std::size_t c = 1; c <= dim; ++c) w[c] = solution[c * columns + s] / scale;
    for (std::size_t c = dim + 1; c < m; ++c) w[c] = solution[c * columns + s] / square;
    magnitudes.add(s, w);
  }
  const ifpm::RowSums sums = magnitudes.sums(dim);
  block.set_row_bound(sums.bound);
  return sums;
}

// What a stencil's row must pass beyond its system's condition: a resolved gradient
// (row_resolution.hpp) at the target x.
struct RowCheck {
  const ifpm::GradientLimits &limits;
  const double *x;
};

// append_weights, the row kept when its gradient is resolved at the scale (the stencil's
// radius); otherwise nothing is left written and false is returned.
bool append_resolved(ifpm::StencilBlock &block, const std::vector<index_t> &stencil, const double *solution,
                     std::size_t columns, std::size_t m, std::size_t dim, double scale, const RowCheck &check) {
  const ifpm::RowSums sums = append_weights(block, stencil, solution, columns, m, dim, scale);
  if (check.limits.resolved(sums.gradient, scale, check.x, dim)) return true;
  block.discard_row();
  return false;
}

// Truncation length of a first-order fit whose gradient rows (scaled offsets) are
// solution[c * columns + s], c = 1..dim: on a quadratic with Hessian H the gradient errs by
// E h, h = the entries of H's upper triangle, E = S_grad Q (Q: the quadratic monomials o_a o_b
// and o_a^2 / 2 of the scaled offsets); returns scale * ||E||_F, a length.
double truncation_length(const ifpm_particles &p, const double *xi, const index_t *points, std::size_t count,
                         const double *solution, std::size_t columns, double scale) {
  const std::size_t dim = p.dim, quadratic_first = dim + 1, full = (dim + 1) * (dim + 2) / 2;
  double error[3][6] = {};
  for (std::size_t s = 0; s < count; ++s) {
    double o[3] = {}, row[10];
    for (std::size_t d = 0; d < dim; ++d) o[d] = (p.positions[points[s] * dim + d] - xi[d]) / scale;
    taylor_row(o, dim, full, row);
    for (std::size_t c = 0; c < dim; ++c)
      for (std::size_t e = quadratic_first; e < full; ++e)
        error[c][e - quadratic_first] += solution[(1 + c) * columns + s] * row[e];
  }
  double sum = 0;
  for (std::size_t c = 0; c < dim; ++c)
    for (std::size_t e = 0; e < full - quadratic_first; ++e) sum += error[c][e] * error[c][e];
  return scale * std::sqrt(sum);
}

// Solves the m x m symmetric positive definite system A X = B (B: m x columns, row-major) in
// place by Cholesky (A's lower triangle becomes the factor, B becomes X); false when a pivot
// is not positive. M is m where the caller knows it at compile time (0: m at run time): the
// loops over the systems' 3 to 10 rows then unroll, the same operations in the same order (the
// run-time loops were 17 % of an IFPM init's instructions).
template <std::size_t M>
bool cholesky_solve_of(double *a, std::size_t m, double *b, std::size_t columns) {
  const std::size_t size = M > 0 ? M : m;
  for (std::size_t j = 0; j < size; ++j) {
    double pivot = a[j * size + j];
    for (std::size_t k = 0; k < j; ++k) pivot -= a[j * size + k] * a[j * size + k];
    if (!(pivot > 0)) return false;
    a[j * size + j] = std::sqrt(pivot);
    for (std::size_t i = j + 1; i < size; ++i) {
      double v = a[i * size + j];
      for (std::size_t k = 0; k < j; ++k) v -= a[i * size + k] * a[j * size + k];
      a[i * size + j] = v / a[j * size + j];
    }
  }
  for (std::size_t c = 0; c < columns; ++c) {
    for (std::size_t i = 0; i < size; ++i) {  // L y = b
      double v = b[i * columns + c];
      for (std::size_t k = 0; k < i; ++k) v -= a[i * size + k] * b[k * columns + c];
      b[i * columns + c] = v / a[i * size + i];
    }
    for (std::size_t i = size; i-- > 0;) {  // L^T x = y
      double v = b[i * columns + c];
      for (std::size_t k = i + 1; k < size; ++k) v -= a[k * size + i] * b[k * columns + c];
      b[i * columns + c] = v / a[i * size + i];
    }
  }
  return true;
}

// The sizes IFPM solves: dim + 1 unknowns at order 1, (dim + 1)(dim + 2) / 2 at order 2.
bool cholesky_solve(double *a, std::size_t m, double *b, std::size_t columns) {
  switch (m) {
    case 2: return cholesky_solve_of<2>(a, m, b, columns);
    case 3: return cholesky_solve_of<3>(a, m, b, columns);
    case 4: return cholesky_solve_of<4>(a, m, b, columns);
    case 6: return cholesky_solve_of<6>(a, m, b, columns);
    case 10: return cholesky_solve_of<10>(a, m, b, columns);
    default: return cholesky_solve_of<0>(a, m, b, columns);
  }
}

// choose_lower_truncation's least squares over the k nearest candidates, k = m+1..count, by the
// normal equations M X = N (M = C^T C, N = C^T Q, accumulated one candidate at a time; offsets
// over the farthest candidate's distance): X's gradient rows are E. Every such set holds the
// nearest m, whose C is well-conditioned (cond <= repair_above, the caller's test), and more
// rows only raise C's singular values: M is positive definite, Cholesky solves it. Lowers best
// to the least truncation length found below it, and best_rows to its k. DIM at compile time,
// so that the small loops unroll (they were 21 % of an IFPM init's instructions with dim at
// run time); the same operations in the same order.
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

// Order 1's search for a stencil that extrapolates less than the nearest (see the top of the
// file). The candidates are scratch.nearest, the candidate_count(m) nearest. Writes the stencil
// chosen into scratch.chosen, and its weights into block; returns false (nothing written) when
// none of them has a smaller truncation length than nearest_length. Subsets are tried only
// while the best length exceeds `extrapolating`.
bool choose_lower_truncation(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, double nearest_length, double extrapolating,
                             const RowCheck &check, IfpmScratch &scratch, ifpm::StencilBlock &block) {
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

// ||C||_1 ||C^+||_1 of a least-squares fit over `rows` scaled rows of C (fill_system()), pinv
// its pseudo-inverse (m x rows, row-major): the 1-norm condition number that
// LocalSolver::invert() estimates for a square system.
double ls_cond(const double *system, const double *pinv, std::size_t rows, std::size_t m) {
  double system_norm = 0, solution_norm = 0;
  for (std::size_t c = 0; c < m; ++c) {
    double sum = 0;
    for (std::size_t r = 0; r < rows; ++r) sum += std::fabs(system[r * m + c]);
    system_norm = std::max(system_norm, sum);
  }
  for (std::size_t r = 0; r < rows; ++r) {
    double sum = 0;
    for (std::size_t c = 0; c < m; ++c) sum += std::fabs(pinv[c * rows + r]);
    solution_norm = std::max(solution_norm, sum);
  }
  const double cond = system_norm * solution_norm;
  return std::isfinite(cond) ? cond : std::numeric_limits<double>::infinity();
}

// The largest 1-norm of a Hessian row of the weights of a fit (solution: m x columns, row-major,
// over the first `rows` columns, offsets over scale), in units of reference^-2. Apply's Hessian
// errs by up to about this gain times eps |f| / reference^2 from the rounding of f alone,
// whatever cond says: a stencil whose points all lie near x_i (random points on a line come
// within 1e-5 spacings of each other at 10^5 points) has a well-conditioned scaled system, but
// its Hessian rows carry 1 / scale^2 with the scale far below the spacing.
double hessian_gain(const double *solution, std::size_t columns, std::size_t rows, std::size_t m,
                    std::size_t dim, double scale, double reference) {
  double gain = 0;
  for (std::size_t e = dim + 1; e < m; ++e) {
    double sum = 0;
    for (std::size_t s = 0; s < rows; ++s) sum += std::fabs(solution[e * columns + s]);
    gain = std::max(gain, sum);
  }
  const double ratio = reference / scale;
  return gain * ratio * ratio;
}

// Order 2 repairs a stencil whose hessian_gain() exceeds this (1D, 2D, 3D; reference: the
// distance to the farthest of the candidate_count(m) nearest). See the top of the file.
// Measured on the nearest sets that pass STENCIL_COND (grids: every interior one): 1D random
// points median 234, 99th percentile 1e4, the largest 6e6 (near-coincident neighbours); 2D random
// median 127, 99th percentile 874; 3D random median 92, 99th percentile 358; a 2D grid's 32 to 72,
// a 3D grid's 22. A gain g bounds apply's rounding of a Hessian by about g eps max|f| / reference^2,
// the reference some 6 spacings in 1D, 2.8 in 2D and 2.1 in 3D: the limits keep that at 0.08
// (1D: half of the particles repaired; at 1000, a third, the largest error of a quadratic came
// within a factor 2 of 100 eps max|f| / spacing^2) and 0.5 (2D, 3D) of that tolerance, and
// leave every grid stencil as it is.
constexpr double hessian_gain_limit[3] = {300, 400, 250};

// Relative difference of distances below which two candidates are equidistant from x_i (a
// shell of a lattice): far above the rounding of grid coordinates, far below what random
// points produce but once in 10^9.
constexpr double shell_tolerance = 1e-9;

// A cut shell is completed by averaging the exact fits through the nearer points and each
// choice of the shell's points, when there are at most this many choices (1D: 2, a 2D grid's
// interior: 6); by least squares over the whole shell otherwise (a 3D grid's interior: 495).
constexpr std::size_t max_shell_choices = 8;

std::size_t binomial(std::size_t n, std::size_t k) {
  std::size_t value = 1;
  for (std::size_t j = 1; j <= k; ++j) value = value * (n - k + j) / j;
  return value;
}

// Order 2's nearest stencil: the m nearest candidates (scratch.nearest, the candidate_count(m)
// nearest, with their squared distances in scratch.dist2), fitted exactly. When the m-th nearest
// ties with the next (a lattice: its nearest m cut a shell of equidistant particles, and the
// index would pick which of them are taken), the whole shell joins the stencil, which stays
// symmetric: the average of the exact fits over the choices of the shell's points that pass
// repair_above (a choice on a conic is singular), or the least-squares fit over the nearer points
// and the whole shell when there are more than max_shell_choices. Writes its weights and returns
// true when its cond is at most repair_above and its hessian_gain() at most the limit; sets cond
// either way (the largest of the fits averaged; +Inf if singular or too few candidates) and
// rows_out to the size of the stencil.
bool order_two_nearest(const ifpm_particles &p, const double *xi, double repair_above, double fallback_cond,
                       const RowCheck &check, IfpmScratch &scratch, ifpm::StencilBlock &block, double &cond,
                       std::size_t &rows_out) {
  const std::size_t dim = p.dim, m = (dim + 1) * (dim + 2) / 2;
  const std::vector<index_t> &candidates = scratch.nearest;
  cond = std::numeric_limits<double>::infinity();
  rows_out = 0;
  if (candidates.size() < m) return false;
  std::size_t rows = m, inner = m - 1;
  const double shell = scratch.dist2[m - 1];
  while (rows < candidates.size() && scratch.dist2[rows] <= shell * (1 + 2 * shell_tolerance)) ++rows;
  while (inner > 0 && scratch.dist2[inner - 1] >= shell * (1 - 2 * shell_tolerance)) --inner;
  rows_out = rows;
  std::vector<index_t> &stencil = scratch.chosen;
  stencil.assign(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(rows));
  double *solution = scratch.chosen_inverse.data();
  double scale = 1;
  if (rows == m) {
    scale = fill_system(p, xi, stencil, m, m, scratch.chosen_system.data());
    cond = scratch.solver.invert(scratch.chosen_system.data(), solution);
  } else if (binomial(rows - inner, m - inner) <= max_shell_choices) {
    // Each choice: the inner points and m - inner of the shell's, nearest first in the stencil.
    // Their scales (the shell's distance) agree to shell_tolerance; each solution is brought to
    // the stencil's scale exactly (gradient rows times scale / its own, Hessian rows squared).
    scale = farthest_distance(p, xi, stencil);
    solution = scratch.inverse.data();
    std::fill(solution, solution + m * rows, 0.0);
    std::vector<index_t> &choice = scratch.chosen_from;
    const std::size_t need = m - inner, shell_size = rows - inner;
    std::size_t pick[10], position[10], fits = 0;
    for (std::size_t j = 0; j < need; ++j) pick[j] = j;
    double largest = 0;
    while (true) {
      choice.assign(stencil.begin(), stencil.begin() + static_cast<std::ptrdiff_t>(inner));
      for (std::size_t s = 0; s < inner; ++s) position[s] = s;
      for (std::size_t j = 0; j < need; ++j) {
        choice.push_back(stencil[inner + pick[j]]);
        position[inner + j] = inner + pick[j];
      }
      const double ratio = scale / fill_system(p, xi, choice, m, m, scratch.chosen_system.data());
      const double choice_cond =
          scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data());
      if (choice_cond <= repair_above) {
        for (std::size_t c = 0; c < m; ++c) {
          const double to_scale = c == 0 ? 1 : c <= dim ? ratio : ratio * ratio;
          for (std::size_t s = 0; s < m; ++s)
            solution[c * rows + position[s]] += to_scale * scratch.chosen_inverse[c * m + s];
        }
        largest = std::max(largest, choice_cond);
        ++fits;
      }
      std::size_t k = need;  // next choice in lexicographic order
      while (k > 0 && pick[k - 1] == shell_size - need + (k - 1)) --k;
      if (k == 0) break;
      ++pick[k - 1];
      for (std::size_t j = k; j < need; ++j) pick[j] = pick[j - 1] + 1;
    }
    if (fits == 0) return false;
    for (std::size_t e = 0; e < m * rows; ++e) solution[e] /= static_cast<double>(fits);
    cond = largest;
  } else {
    scale = fill_system(p, xi, stencil, rows, m, scratch.chosen_system.data());
    if (scratch.solver.pseudo_inverse(scratch.chosen_system.data(), rows, fallback_cond, solution) == m)
      cond = ls_cond(scratch.chosen_system.data(), solution, rows, m);
  }
  if (!(cond <= repair_above)) return false;
  const double reference = std::sqrt(scratch.dist2.back());
  if (!(hessian_gain(solution, rows, rows, m, dim, scale, reference) <= hessian_gain_limit[dim - 1]))
    return false;
  return append_resolved(block, stencil, solution, rows, m, dim, scale, check);
}

// Order 2's repair 1: the least-squares fit over the k nearest candidates (scratch.nearest,
// squared distances in scratch.dist2) for the smallest k above first_rows that cuts no shell
// (shell_tolerance) and whose fit has ls_cond() <= repair_above and hessian_gain() <= the
// limit: the fewest, nearest points that meet both, so that the truncation error of a smooth
// field grows least. The k are screened by the normal equations M X = C^T (M = C^T C accumulated
// one candidate at a time, offsets over the farthest candidate's distance, X = C^+ when M is
// positive definite: a screen with cond <= repair_above loses at most cond^2 eps); the fit
// chosen is solved by the SVD. Writes scratch.chosen and the weights; returns false (nothing
// written) when no k passes.
bool order_two_least_squares(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, std::size_t first_rows, const RowCheck &check,
                             IfpmScratch &scratch, ifpm::StencilBlock &block) {
  const std::size_t dim = p.dim, m = (dim + 1) * (dim + 2) / 2;
  const std::vector<index_t> &candidates = scratch.nearest;
  const std::size_t count = candidates.size();
  if (count <= first_rows) return false;
  const double scale = farthest_distance(p, xi, candidates);
  if (!(scale > 0)) return false;
  const double reference = std::sqrt(scratch.dist2.back());
  double *rows = scratch.system.data(), *solution = scratch.inverse.data();  // count x m, m x count
  for (std::size_t k = 0; k < count; ++k) {
    double o[3] = {};
    for (std::size_t d = 0; d < dim; ++d) o[d] = (p.positions[candidates[k] * dim + d] - xi[d]) / scale;
    taylor_row(o, dim, m, &rows[k * m]);
  }
  // Whether the fit over the `used` nearest passes, given M's lower triangle and C's column sums
  // over them.
  auto passes = [&](std::size_t used, const double *gram, const double *column_sum) {
    const std::size_t last = used - 1;
    if (!(scratch.dist2[last] > 0)) return false;
    double factor[100];
    for (std::size_t a = 0; a < m; ++a)
      for (std::size_t b = 0; b <= a; ++b) factor[a * m + b] = factor[b * m + a] = gram[a * m + b];
    for (std::size_t c = 0; c < m; ++c)
      for (std::size_t s = 0; s < used; ++s) solution[c * used + s] = rows[s * m + c];
    if (!cholesky_solve(factor, m, solution, used)) return false;
    // In the k nearest's own scale (fill_system()) the offsets are `stretch` times longer, the
    // gradient columns of C stretch times larger and the Hessian columns stretch^2 (C^+'s rows
    // the inverse): the cond order_two_nearest() would see.
    const double stretch = scale / std::sqrt(scratch.dist2[last]);
    double column_factor[10];
    for (std::size_t c = 0; c < m; ++c)
      column_factor[c] = c == 0 ? 1 : c <= dim ? stretch : stretch * stretch;
    double system_norm = 0, solution_norm = 0;
    for (std::size_t c = 0; c < m; ++c) system_norm = std::max(system_norm, column_sum[c] * column_factor[c]);
    for (std::size_t s = 0; s < used; ++s) {
      double sum = 0;
      for (std::size_t c = 0; c < m; ++c) sum += std::fabs(solution[c * used + s]) / column_factor[c];
      solution_norm = std::max(solution_norm, sum);
    }
    return system_norm * solution_norm <= repair_above &&
           hessian_gain(solution, used, used, m, dim, scale, reference) <= hessian_gain_limit[dim - 1];
  };
  auto accumulate = [&](std::size_t k, double *gram, double *column_sum) {
    const double *row = &rows[k * m];
    for (std::size_t a = 0; a < m; ++a) {
      column_sum[a] += std::fabs(row[a]);
      for (std::size_t b = 0; b <= a; ++b) gram[a * m + b] += row[a] * row[b];
    }
  };
  double gram[100] = {}, column_sum[10] = {};
  std::size_t chosen_rows = 0;
  for (std::size_t k = 0; k < count; ++k) {
    accumulate(k, gram, column_sum);
    const std::size_t used = k + 1;
    if (used <= first_rows || used < m) continue;
    if (used < count && scratch.dist2[used] <= scratch.dist2[k] * (1 + 2 * shell_tolerance)) continue;
    if (passes(used, gram, column_sum)) {
      chosen_rows = used;
      break;
    }
  }
  if (chosen_rows == 0) return false;
  std::vector<index_t> &stencil = scratch.chosen;
  stencil.assign(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(chosen_rows));
  const double fit_scale = fill_system(p, xi, stencil, chosen_rows, m, scratch.chosen_system.data());
  if (scratch.solver.pseudo_inverse(scratch.chosen_system.data(), chosen_rows, fallback_cond,
                                    scratch.chosen_inverse.data()) != m)
    return false;
  return append_resolved(block, stencil, scratch.chosen_inverse.data(), chosen_rows, m, dim, fit_scale, check);
}

// Greedy affinely independent subset of the candidates, nearest first (Gram-Schmidt on the
// directions from the first point taken). Returns true when m points were found.
bool choose_independent(const ifpm_particles &p, const double *xi, const std::vector<index_t> &candidates,
                        std::size_t m, std::vector<index_t> &chosen) {
  const std::size_t dim = p.dim;
  double basis[3][3];
  std::size_t rank = 0;
  chosen.clear();
  for (index_t c : candidates) {
    const double *xc = &p.positions[c * dim];
    if (chosen.empty()) {
      chosen.push_back(c);
      continue;
    }
    const double *anchor = &p.positions[chosen[0] * dim];
    double v[3], local_scale = 0;
    for (std::size_t d = 0; d < dim; ++d) {
      v[d] = xc[d] - anchor[d];
      local_scale = std::max(local_scale, std::fabs(xc[d] - xi[d]));
      local_scale = std::max(local_scale, std::fabs(v[d]));
    }
    for (std::size_t b = 0; b < rank; ++b) {
      double dot = 0;
      for (std::size_t d = 0; d < dim; ++d) dot += v[d] * basis[b][d];
      for (std::size_t d = 0; d < dim; ++d) v[d] -= dot * basis[b][d];
    }
    double norm = 0;
    for (std::size_t d = 0; d < dim; ++d) norm += v[d] * v[d];
    norm = std::sqrt(norm);
    if (!(norm > independence_tolerance * local_scale)) continue;
    for (std::size_t d = 0; d < dim; ++d) basis[rank][d] = v[d] / norm;
    ++rank;
    chosen.push_back(c);
    if (chosen.size() == m) return true;
  }
  return false;
}

// Order 2's repair 2: the nearest candidates whose rows of C are linearly independent, taken
// greedily nearest first (Gram-Schmidt on the rows, offsets in units of the distance to the
// farthest candidate). Returns true when m were found.
bool choose_unisolvent(const ifpm_particles &p, const double *xi, const std::vector<index_t> &candidates,
                       std::size_t m, std::vector<index_t> &chosen) {
  const std::size_t dim = p.dim;
  const double scale = farthest_distance(p, xi, candidates);
  if (!(scale > 0)) return false;
  double basis[10][10];
  chosen.clear();
  for (index_t c : candidates) {
    double o[3], v[10];
    for (std::size_t d = 0; d < dim; ++d) o[d] = (p.positions[c * dim + d] - xi[d]) / scale;
    taylor_row(o, dim, m, v);
    double length = 0;
    for (std::size_t e = 0; e < m; ++e) length += v[e] * v[e];
    length = std::sqrt(length);
    for (std::size_t b = 0; b < chosen.size(); ++b) {
      double dot = 0;
      for (std::size_t e = 0; e < m; ++e) dot += v[e] * basis[b][e];
      for (std::size_t e = 0; e < m; ++e) v[e] -= dot * basis[b][e];
    }
    double norm = 0;
    for (std::size_t e = 0; e < m; ++e) norm += v[e] * v[e];
    norm = std::sqrt(norm);
    if (!(norm > independence_tolerance * length)) continue;
    for (std::size_t e = 0; e < m; ++e) basis[chosen.size()][e] = v[e] / norm;
    chosen.push_back(c);
    if (chosen.size() == m) return true;
  }
  return false;
}

void ifpm_build_block(const ifpm::BuildInput &input, ifpm::StencilBlock &block) {
  const ifpm_particles &p = input.particles;
  const std::size_t dim = p.dim;
  const std::size_t m = ifpm::plan_components(dim, static_cast<std::size_t>(input.settings.order));
  const bool second_order = m > dim + 1;
  const double cond_max = input.settings.cond_max;
  const double repair_above = std::min(input.settings.stencil_cond, cond_max);
  const ifpm::GradientLimits limits(cond_max);
  block.start(m, m);
  IfpmScratch scratch(m, dim);

  bool wanted_candidates = second_order;  // by the target before (see nearest below)
  for (std::size_t t = block.first_slot; t < block.first_slot + block.count; ++t) {
    const double *xi = input.target(t);
    const index_t self = input.self_of(t);

    // The k nearest sources other than the target's own particle (and their squared distances
    // in scratch.dist2). The order (distance, then tie rank) is total, so a smaller query's
    // answer is the prefix of a larger one's: the target's queries are answered from its largest
    // so far, and its first asks for the candidate_count(m) nearest straight away when the
    // previous target (its neighbour in the spatial order) wanted them, as order 2 always does
    // and order 1 does where the nearest set extrapolates (most particles of a random set, few
    // of a grid's). One query then serves the m nearest and the candidates: the kd-tree's
    // queries were 22 % of an IFPM 2D init's instructions. The answers are the same either way.
    scratch.queried_k = 0;
    const bool prefetch = wanted_candidates;
    wanted_candidates = false;
    auto nearest = [&](std::size_t k, std::vector<index_t> &out) {
      wanted_candidates = wanted_candidates || k >= candidate_count(m);
      if (k > scratch.queried_k && !(scratch.queried.size() < scratch.queried_k)) {
        scratch.queried_k = std::max(k, prefetch ? candidate_count(m) : k);
        if (self != ifpm::no_source)
          input.nearest_search->nearest_of(self, scratch.queried_k, scratch.queried, scratch.queried_dist2);
        else
          input.nearest_search->nearest(xi, scratch.queried_k, SIZE_MAX, scratch.queried, scratch.queried_dist2);
      }
      const auto found = static_cast<std::ptrdiff_t>(std::min(k, scratch.queried.size()));
      out.assign(scratch.queried.begin(), scratch.queried.begin() + found);
      scratch.dist2.assign(scratch.queried_dist2.begin(), scratch.queried_dist2.begin() + found);
    };
    nearest(m, scratch.nearest);
    if (scratch.nearest.empty()) {  // a set of one particle: value f_i, gradient 0
      ifpm::finish_target(input, block, std::numeric_limits<double>::infinity(),
                          IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER, self);
      continue;
    }
    // Weights are for f_j - f_ref: the particle itself, or at a point that is no particle its
    // nearest source (whose own term is then f_ref - f_ref = 0).
    const index_t reference = self != ifpm::no_source ? self : scratch.nearest[0];
    const RowCheck check{limits, xi};

    double cond = std::numeric_limits<double>::infinity();
    if (second_order) {
      nearest(candidate_count(m), scratch.nearest);
      std::size_t nearest_rows = 0;
      if (order_two_nearest(p, xi, repair_above, input.settings.fallback_cond(), check, scratch, block, cond,
                            nearest_rows)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
        continue;
      }
      if (order_two_least_squares(p, xi, repair_above, input.settings.fallback_cond(), nearest_rows, check,
                                  scratch, block)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
        continue;
      }
    } else if (scratch.nearest.size() == m) {
      const double scale = fill_system(p, xi, scratch.nearest, m, m, scratch.system.data());
      cond = scratch.solver.invert(scratch.system.data(), scratch.inverse.data());
      if (cond <= repair_above) {
        // The search is for a particle's own stencil; a target that is no particle keeps the
        // nearest fit, which passes through a source it coincides with.
        if (self != ifpm::no_source && input.settings.stencil_search) {
          const double length =
              truncation_length(p, xi, scratch.nearest.data(), m, scratch.inverse.data(), m, scale);
          const double extrapolating = search_above[dim - 1] * nearest_distance(p, xi, scratch.nearest);
          if (length > extrapolating) {
            nearest(candidate_count(m), scratch.nearest);
            if (choose_lower_truncation(p, xi, repair_above, input.settings.fallback_cond(), length,
                                        extrapolating, check, scratch, block)) {
              ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
              continue;
            }
            nearest(m, scratch.nearest);
          }
        }
        if (append_resolved(block, scratch.nearest, scratch.inverse.data(), m, m, dim, scale, check)) {
          ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
          continue;
        }
        // An unresolved nearest set (its points on a line or plane to the coordinates' rounding)
        // is repaired as a singular one.
      }
    }

    // Repair 1: a least-squares fit over the nearest candidates, when they span the space.
    nearest(candidate_count(m), scratch.nearest);
    const std::size_t rows = std::max(scratch.nearest.size(), m);
    const double scale = fill_system(p, xi, scratch.nearest, rows, m, scratch.system.data());
    const std::size_t rank =
        scratch.solver.pseudo_inverse(scratch.system.data(), rows, input.settings.fallback_cond(),
                                      scratch.inverse.data());
    if (rank == m && append_resolved(block, scratch.nearest, scratch.inverse.data(), rows, m, dim, scale, check)) {
      ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
      continue;
    }

    // Repair 2: the candidates lie on a lower-dimensional set (a line of particles, a column
    // of a grid spaced 1e-6 in y, a cluster): walk further along the nearest-neighbour list,
    // 4x wider each time (ifpm_reach.hpp), for the nearest affinely independent set.
    bool independent = false;
    const std::size_t walk_factor = ifpm::repair_walk_factor;
    for (std::size_t count = walk_factor * candidate_count(m);; count *= walk_factor) {
      nearest(count, scratch.chosen_from);
      independent = second_order ? choose_unisolvent(p, xi, scratch.chosen_from, m, scratch.chosen)
                                 : choose_independent(p, xi, scratch.chosen_from, m, scratch.chosen);
      if (independent || scratch.chosen_from.size() < count || ifpm::repair_walk_done(count, m)) break;
    }
    if (independent) {
      const double chosen_scale = fill_system(p, xi, scratch.chosen, m, m, scratch.chosen_system.data());
      if (scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data()) <= cond_max &&
          append_resolved(block, scratch.chosen, scratch.chosen_inverse.data(), m, m, dim, chosen_scale, check)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
        continue;
      }
    }

    // Nothing spans the space: the truncated least-squares fit of repair 1 recovers what it
    // can (the gradient along a line of particles), flagged.
    unsigned flags = IFPM_FLAG_STENCIL_REPAIRED | IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER;
    // Rank 1: the candidates are one point as far as the fit can tell, and their mean would
    // be no value for x_i. Keep f_i with gradient 0 (an empty differenced stencil).
    if (rank > 1) append_weights(block, scratch.nearest, scratch.inverse.data(), rows, m, dim, scale);
    ifpm::finish_target(input, block, cond, flags, reference);
  }
}
const ifpm_approx_type ifpm_type = {"ifpm", false, true, ifpm_build_block};

}  // namespace

extern "C" {
IFPM_API const ifpm_approx_type *ifpm_approx_ifpm = &ifpm_type;
}
