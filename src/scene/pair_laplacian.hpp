// Laplacians of the pair form
//   lap u_i = sum_j w_ij (u_j - u_i),
// stored as a list of (neighbour, weight) pairs per particle. Two builders:
//   brookshaw_laplacian  - SPH's (Brookshaw 1985), w_ij = -2 V_j (r_ij . grad W_ij) / |r_ij|^2;
//   positive_laplacian   - second-order positive stencils (positive_stencil.cpp), for FPM on
//                          the kernel's neighbours and for IFPM on the nearest particles.
// Both have w_ij >= 0, so the operator has zero row sums and nonnegative off-diagonal entries:
// its eigenvalues have nonpositive real part (Gershgorin discs centred at -a_i of radius a_i,
// a_i = sum_j w_ij), and explicit Euler with D dt a_i <= 1 makes each new value a convex
// combination of old ones (no new extrema).
#ifndef IFPM_SCENE_PAIR_LAPLACIAN_HPP
#define IFPM_SCENE_PAIR_LAPLACIAN_HPP

#include <cstddef>
#include <vector>

#include <ifpm/ifpm_kernel.h>

#include "neighbours/search.hpp"
#include "scene/layout.hpp"

namespace ifpm::scene {

struct PairLaplacian {
  // particle i's pairs are [offsets[i], offsets[i+1]) of neighbours and weights
  std::vector<std::size_t> offsets{0};
  std::vector<index_t> neighbours;
  std::vector<double> weights;
  std::size_t inconsistent = 0;  // positive_laplacian: evolving particles without a consistent stencil

  void apply(const double *u, double *lap) const;
  // max_i sum_j w_ij over the particles that evolve (fixed[i] false; all if fixed is null):
  // explicit Euler keeps the maximum principle for D dt <= 1 / this.
  double largest_diagonal(const std::vector<bool> *fixed = nullptr) const;
};

// SPH's Brookshaw Laplacian over the kernel's neighbours; coincident particles carry no difference
// and are left out, and so are neighbours at the edge of the support (weight 0).
PairLaplacian brookshaw_laplacian(const ParticleLayout &layout, const ifpm_kernel *kernel);

// Candidate pairs for IFPM's Laplacian (and the wider sets of positive_laplacian): the `count`
// nearest other particles at a positive distance, weighted (1 - r_j^2 / (1.1 r_count)^2)^2,
// which favours the closest as IFPM does; only for the particles with (*only)[i] if given.
// `search` is over the layout's own points.
PairLaplacian nearest_candidates(const ParticleLayout &layout, const NeighbourSearch &search,
                                 std::size_t count, const std::vector<bool> *only = nullptr);

// The positive stencil of every particle not fixed (fixed rows stay empty), closest to the
// candidates' weights and exact for the Laplacian of every quadratic (positive_stencil.cpp).
// A particle whose candidates admit none tries the 4 widen_from and then 16 widen_from
// nearest particles (from `search` over the layout's points; built here, once, if null and
// needed); `inconsistent` counts those still without one.
PairLaplacian positive_laplacian(const ParticleLayout &layout, const PairLaplacian &candidates,
                                 const std::vector<bool> &fixed, std::size_t widen_from,
                                 const NeighbourSearch *search = nullptr);

}  // namespace ifpm::scene

#endif
