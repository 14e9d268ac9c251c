// A spatially coherent order of points (Morton / Z-order of a grid of about one point per
// cell). Init walks particles in this order so that consecutive queries touch the same memory;
// results are still reported in the caller's order.
#ifndef IFPM_NEIGHBOURS_SPATIAL_ORDER_HPP
#define IFPM_NEIGHBOURS_SPATIAL_ORDER_HPP

#include <cstddef>
#include <vector>

#include "neighbours/search.hpp"

namespace ifpm {

// The keys are computed on `threads` OpenMP threads; the order is the same for any count.
std::vector<index_t> spatial_order(const double *points, std::size_t n, std::size_t dim, int threads = 1);

}  // namespace ifpm

#endif
