// How far IFPM's search and repairs (ifpm.cpp) read along a particle's nearest-neighbour list,
// shared with libifpm_mpi, whose halos must hold every particle a row can read: the two used to
// state these numbers apart, and the copy drifted (it had order 2 read the m nearest, while
// order 2's nearest stencil reads the candidate_count(m) nearest for its Hessian gain).
#ifndef IFPM_APPROX_IFPM_REACH_HPP
#define IFPM_APPROX_IFPM_REACH_HPP

#include <algorithm>
#include <cstddef>

namespace ifpm {

// The unknowns of IFPM's fit (m): f_i, the gradient and, at order 2, the Hessian's upper triangle.
constexpr std::size_t ifpm_unknowns(std::size_t dim, int order) {
  return order == 2 ? (dim + 1) * (dim + 2) / 2 : dim + 1;
}

// The candidates of the order-1 stencil search, of repair 1 and of order 2's nearest stencil
// (its Hessian gain is in units of the farthest one's distance) and repairs: a least-squares fit
// over 4m points is well determined, and 12 keeps 1D and 2D order 1 from fitting too few.
constexpr std::size_t candidate_count(std::size_t m) { return std::max<std::size_t>(4 * m, 12); }

// Repair 2's walk along the nearest-neighbour list looks at this many times more candidates
// each step, starting from repair_walk_factor * candidate_count(m), and stops once it has looked
// at max_candidates per unknown: enough to see past a cluster of a thousand nearly coincident
// particles, while bounding the cost of a set that is degenerate everywhere (all on one line) to
// a k-nearest query of 3072 (2D) per particle.
constexpr std::size_t repair_walk_factor = 4;
constexpr std::size_t max_candidates = 1024;

constexpr bool repair_walk_done(std::size_t count, std::size_t m) { return count >= max_candidates * m; }

// The last (largest) query of repair 2's walk: the most a repaired row can ever read.
constexpr std::size_t largest_repair_walk(std::size_t m) {
  std::size_t count = repair_walk_factor * candidate_count(m);
  while (!repair_walk_done(count, m)) count *= repair_walk_factor;
  return count;
}

// The most nearest neighbours a row that is not repaired (no IFPM_FLAG_STENCIL_REPAIRED) can
// read: the m nearest in 1D at order 1 (which never searches); otherwise the candidate_count(m)
// nearest, of the order-1 stencil search (2D, 3D) or of order 2's Hessian gain.
constexpr std::size_t ifpm_stencil_reach(std::size_t dim, int order) {
  const std::size_t m = ifpm_unknowns(dim, order);
  return dim == 1 && order != 2 ? m : candidate_count(m);
}

// The most a repaired row can read.
constexpr std::size_t ifpm_repair_reach(std::size_t dim, int order) {
  return largest_repair_walk(ifpm_unknowns(dim, order));
}

}  // namespace ifpm

#endif
