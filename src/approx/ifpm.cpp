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
// At a target y that is no particle there is no f(y) to take out of the fit: C = [1, x_j - y]
// over the dim+1 nearest sources determines value and gradient, with the same repairs, and the
// weights are stored for f_j - f_ref, ref the nearest source.
//
// Order 2 (IFPM_PARAM_ORDER = 2): the quadratic Taylor fit through the m = (dim+1)(dim+2)/2
// (3, 6, 10) nearest other particles, the smallest set that determines it,
//   C = [1, o, o_a o_b (a < b), o_a^2 / 2],  o = (x_j - x_i)/L,  c = [f_i, L grad f_i, L^2 H_ab],
// f_i an unknown as at order 1. Points on a conic (2D) or a quadric (3D) make C singular: a
// regular grid's six nearest neighbours of a node are such a set, so the repair chain matters
// more than at order 1. Repair 1 is the least-squares fit over 4m nearest candidates; repair 2
// the nearest unisolvent set (greedy: a candidate is taken when its row of C is independent of
// the rows taken, nearest first); repair 3 the truncated fit.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx/method.hpp"
#include "linalg/local_solver.hpp"

namespace {

using ifpm::index_t;

// Relative distance from the affine hull of the points taken so far below which a candidate
// is treated as lying on it.
constexpr double independence_tolerance = 1e-2;

std::size_t candidate_count(std::size_t m) { return std::max<std::size_t>(4 * m, 12); }

// The repair looks at no more than this many candidates per unknown: enough to see past a
// cluster of a thousand nearly coincident particles, while bounding the cost of a set that is
// degenerate everywhere (all on one line) to a k-nearest query of 3072 (2D) per particle.
constexpr std::size_t max_candidates = 1024;

// Scratch of one block, sized once.
struct IfpmScratch {
  IfpmScratch(std::size_t m, std::size_t dim)
      : solver(m, std::max(candidate_count(m), m), dim), system(std::max(candidate_count(m), m) * m),
        inverse(std::max(candidate_count(m), m) * m), chosen_system(m * m), chosen_inverse(m * m) {}
  ifpm::LocalSolver solver;
  std::vector<index_t> nearest, chosen_from, chosen;
  // system/inverse hold the least-squares fit of repair 1, which repair 2 must not overwrite:
  // it is the last resort when repair 2 finds nothing.
  std::vector<double> dist2, system, inverse, chosen_system, chosen_inverse;
};

// Row of C at offset o (already divided by the scale): [1, o] at order 1, [1, o, P2(o)] at
// order 2 with P2 = o_a o_b (a < b) and o_a^2 / 2 (a = b), upper triangle row by row.
void taylor_row(const double *o, std::size_t dim, std::size_t m, double *row) {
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

// Weights of the solution c = S F where S (m x columns) is the inverse or pseudo-inverse.
// The gradient rows carry 1/scale back out, the Hessian rows (order 2) 1/scale^2.
void append_weights(ifpm::StencilBlock &block, const std::vector<index_t> &stencil, const double *solution,
                    std::size_t columns, std::size_t m, std::size_t dim, double scale) {
  const double square = scale * scale;
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    double *w = block.append(stencil[s]);
    w[0] = solution[s];
    for (std::size_t c = 1; c <= dim; ++c) w[c] = solution[c * columns + s] / scale;
    for (std::size_t c = dim + 1; c < m; ++c) w[c] = solution[c * columns + s] / square;
  }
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
  block.start(m, m);
  IfpmScratch scratch(m, dim);

  for (std::size_t t = block.first_slot; t < block.first_slot + block.count; ++t) {
    const double *xi = input.target(t);
    const index_t self = input.self_of(t);
    // The k nearest sources other than the target's own particle.
    auto nearest = [&](std::size_t k, std::vector<index_t> &out) {
      if (self != ifpm::no_source)
        input.nearest_search->nearest_of(self, k, out, scratch.dist2);
      else
        input.nearest_search->nearest(xi, k, SIZE_MAX, out, scratch.dist2);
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

    double cond = std::numeric_limits<double>::infinity();
    if (scratch.nearest.size() == m) {
      const double scale = fill_system(p, xi, scratch.nearest, m, m, scratch.system.data());
      cond = scratch.solver.invert(scratch.system.data(), scratch.inverse.data());
      if (cond <= repair_above) {
        append_weights(block, scratch.nearest, scratch.inverse.data(), m, m, dim, scale);
        ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
        continue;
      }
    }

    // Repair 1: a least-squares fit over the nearest candidates, when they span the space.
    nearest(candidate_count(m), scratch.nearest);
    const std::size_t rows = std::max(scratch.nearest.size(), m);
    const double scale = fill_system(p, xi, scratch.nearest, rows, m, scratch.system.data());
    const std::size_t rank =
        scratch.solver.pseudo_inverse(scratch.system.data(), rows, input.settings.fallback_cond(),
                                      scratch.inverse.data());
    if (rank == m) {
      append_weights(block, scratch.nearest, scratch.inverse.data(), rows, m, dim, scale);
      ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
      continue;
    }

    // Repair 2: the candidates lie on a lower-dimensional set (a line of particles, a column
    // of a grid spaced 1e-6 in y, a cluster): walk further along the nearest-neighbour list,
    // 4x wider each time, for the nearest affinely independent set.
    bool independent = false;
    for (std::size_t count = 4 * candidate_count(m);; count *= 4) {
      nearest(count, scratch.chosen_from);
      independent = second_order ? choose_unisolvent(p, xi, scratch.chosen_from, m, scratch.chosen)
                                 : choose_independent(p, xi, scratch.chosen_from, m, scratch.chosen);
      if (independent || scratch.chosen_from.size() < count || count >= max_candidates * m) break;
    }
    if (independent) {
      const double chosen_scale = fill_system(p, xi, scratch.chosen, m, m, scratch.chosen_system.data());
      if (scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data()) <= cond_max) {
        append_weights(block, scratch.chosen, scratch.chosen_inverse.data(), m, m, dim, chosen_scale);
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
