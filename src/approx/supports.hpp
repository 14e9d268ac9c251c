// Each target's smoothing length for the kernel methods: automatic supports from the k-th
// nearest neighbour (IFPM_PARAM_SUPPORT_NEIGHBOURS), or the particles' own lengths.
#ifndef IFPM_APPROX_SUPPORTS_HPP
#define IFPM_APPROX_SUPPORTS_HPP

#include <vector>

#include "approx/method.hpp"

namespace ifpm {

// Whether a's plan on the sources p gives its targets smoothing lengths of their own.
bool has_target_smoothing_lengths(const Approximator &a, const ifpm_particles &p);

// The radius of the first query for a particle's k-th neighbour on a grid: 1.2 times the
// distance that holds k+1 particles at the set's mean density (over the axes its bounding box
// spans); 0 if all particles coincide.
double first_neighbour_radius(const ifpm_particles &p, std::size_t k);

// The smoothing length of every target slot (the caller checked has_target_smoothing_lengths):
// with SUPPORT_NEIGHBOURS = k, SUPPORT_FACTOR times the distance to the k-th nearest other source
// divided by the kernel's support ratio (the kernel's h where that distance is 0); otherwise
// the particle's own length, or at a target that is no particle that of its nearest source.
// sorted holds the sources in the plan's order, target_xs the m targets by slot, target_self
// each slot's source (null: slot t is source t; no_source: a point that is no particle).
// Sources' k-th distances come from `grid` if given (radius queries from grid_radius up),
// everything else from `nearest` (which must then be given). May throw std::bad_alloc.
std::vector<double> target_smoothing_lengths(const Approximator &a, const ifpm_particles &sorted,
                                             const NeighbourSearch *nearest, const GridSearch *grid,
                                             double grid_radius, const double *target_xs,
                                             const index_t *target_self, std::size_t m);

}  // namespace ifpm

#endif
