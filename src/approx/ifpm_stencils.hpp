// IFPM's stencils, what its files share: the scratch of a block, the Taylor rows and the
// systems over a stencil, the weights written from a solution, the truncation length, and the
// searches and repairs that ifpm.cpp's builder calls (ifpm_order_one.cpp, ifpm_order_two.cpp,
// ifpm_repairs.cpp). The small functions are inline, as they were in one file.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <vector>

#include "approx/ifpm_reach.hpp"
#include "approx/method.hpp"
#include "approx/row_resolution.hpp"
#include "linalg/local_solver.hpp"

namespace ifpm {

// Scratch of one block, sized once.
struct IfpmScratch {
  IfpmScratch(std::size_t m, std::size_t dim)
      : solver(m, std::max(candidate_count(m), m), dim),
        system(std::max(candidate_count(m), m) * m),
        inverse(std::max(candidate_count(m), m) * m),
        chosen_system(std::max(candidate_count(m), m) * m),
        chosen_inverse(std::max(candidate_count(m), m) * m) {}
  LocalSolver solver;
  std::vector<index_t> nearest, chosen_from, chosen;
  // system/inverse hold the least-squares fit of repair 1, which repair 2 must not overwrite:
  // it is the last resort when repair 2 finds nothing.
  std::vector<double> dist2, system, inverse, chosen_system, chosen_inverse;
  // The target's largest query so far (see ifpm_build_block's nearest).
  IndexList queried;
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
inline double farthest_distance(const ifpm_particles &p, const double *xi, const std::vector<index_t> &points) {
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
inline double nearest_distance(const ifpm_particles &p, const double *xi, const std::vector<index_t> &points) {
  double r2 = 0;
  for (std::size_t d = 0; d < p.dim; ++d) {
    const double r = p.positions[points[0] * p.dim + d] - xi[d];
    r2 += r * r;
  }
  return std::sqrt(r2);
}

// Rows [1, (x_j - x_i)/scale] (order 2: and the quadratic terms, taylor_row()) for the stencil
// points; returns the scale (largest distance, 1 if all coincide with x_i).
inline double fill_system(const ifpm_particles &p, const double *xi, const std::vector<index_t> &stencil,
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
inline RowSums append_weights(StencilBlock &block, const std::vector<index_t> &stencil, const double *solution,
                             std::size_t columns, std::size_t m, std::size_t dim, double scale) {
  const double square = scale * scale;
  RowMagnitudes magnitudes(m);
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    double *w = block.append(stencil[s]);
    w[0] = solution[s];
    for (std::size_t c = 1; c <= dim; ++c) w[c] = solution[c * columns + s] / scale;
    for (std::size_t c = dim + 1; c < m; ++c) w[c] = solution[c * columns + s] / square;
    magnitudes.add(s, w);
  }
  const RowSums sums = magnitudes.sums(dim);
  block.set_row_bound(sums.bound);
  return sums;
}

// What a stencil's row must pass beyond its system's condition: a resolved gradient
// (row_resolution.hpp) at the target x.
struct RowCheck {
  const GradientLimits &limits;
  const double *x;
};

// append_weights, the row kept when its gradient is resolved at the scale (the stencil's
// radius); otherwise nothing is left written and false is returned.
inline bool append_resolved(StencilBlock &block, const std::vector<index_t> &stencil, const double *solution,
                     std::size_t columns, std::size_t m, std::size_t dim, double scale, const RowCheck &check) {
  const RowSums sums = append_weights(block, stencil, solution, columns, m, dim, scale);
  if (check.limits.resolved(sums.gradient, scale, check.x, dim)) return true;
  block.discard_row();
  return false;
}

// Truncation length of a first-order fit whose gradient rows (scaled offsets) are
// solution[c * columns + s], c = 1..dim: on a quadratic with Hessian H the gradient errs by
// E h, h = the entries of H's upper triangle, E = S_grad Q (Q: the quadratic monomials o_a o_b
// and o_a^2 / 2 of the scaled offsets); returns scale * ||E||_F, a length.
inline double truncation_length(const ifpm_particles &p, const double *xi, const index_t *points, std::size_t count,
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

// Order 1's search for a stencil that extrapolates less than the nearest (ifpm_order_one.cpp).
bool choose_lower_truncation(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, double nearest_length, double extrapolating,
                             const RowCheck &check, IfpmScratch &scratch, StencilBlock &block);

// Order 2's nearest stencil, shells completed, and its repair 1 (ifpm_order_two.cpp).
bool order_two_nearest(const ifpm_particles &p, const double *xi, double repair_above, double fallback_cond,
                       const RowCheck &check, IfpmScratch &scratch, StencilBlock &block, double &cond,
                       std::size_t &rows_out);
bool order_two_least_squares(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, std::size_t first_rows, const RowCheck &check,
                             IfpmScratch &scratch, StencilBlock &block);

// The target's k nearest sources (the builder's query, which also fills scratch.dist2).
using NearestQuery = std::function<void(std::size_t k, std::vector<index_t> &out)>;

// The degenerate repair's walk (ifpm_repairs.cpp): along the nearest-neighbour list, 4x wider
// each time (ifpm_reach.hpp), for the nearest affinely independent set (order 1) or unisolvent
// set (order 2) of m points, left in scratch.chosen (the list read in scratch.chosen_from).
// Returns true when one was found.
bool walk_to_independent_set(const ifpm_particles &p, const double *xi, std::size_t m, bool second_order,
                             IfpmScratch &scratch, const NearestQuery &nearest);

}  // namespace ifpm
