// IFPM's repair of a degenerate nearest set (its points on a line, a plane, a cluster): the
// walk along the nearest-neighbour list for the nearest affinely independent (order 1) or
// unisolvent (order 2) set.
#include <algorithm>
#include <cmath>
#include <vector>

#include "approx/ifpm_stencils.hpp"

namespace ifpm {
namespace {

// Relative distance from the affine hull of the points taken so far below which a candidate
// is treated as lying on it.
constexpr double independence_tolerance = 1e-2;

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

}  // namespace

bool walk_to_independent_set(const ifpm_particles &p, const double *xi, std::size_t m, bool second_order,
                             IfpmScratch &scratch, const NearestQuery &nearest) {
  bool independent = false;
  const std::size_t walk_factor = repair_walk_factor;
  for (std::size_t count = walk_factor * candidate_count(m);; count *= walk_factor) {
    nearest(count, scratch.chosen_from);
    independent = second_order ? choose_unisolvent(p, xi, scratch.chosen_from, m, scratch.chosen)
                               : choose_independent(p, xi, scratch.chosen_from, m, scratch.chosen);
    if (independent || scratch.chosen_from.size() < count || repair_walk_done(count, m)) break;
  }
  return independent;
}

}  // namespace ifpm
