// Supports that fit the cloud. With one smoothing length for all particles a kernel method is
// accurate only where the cloud is nearly uniform; SPH codes instead adapt h_i to a neighbour
// count, which is what SUPPORT_NEIGHBOURS does: h_i from the distance to the k-th nearest
// neighbour, so a graded set gets small supports where it is fine and large ones where it is
// coarse, with about the same neighbour count everywhere.
#include "approx/supports.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <new>

#include "neighbours/bounding_box.hpp"

namespace ifpm {

bool has_target_smoothing_lengths(const Approximator &a, const ifpm_particles &p) {
  return a.type->needs_kernel && (a.settings.support_neighbours > 0 || !p.smoothing_lengths.empty());
}

double first_neighbour_radius(const ifpm_particles &p, std::size_t k) {
  const BoundingBox box = bounding_box(p.positions.data(), p.n, p.dim);
  double volume = 1;
  std::size_t axes = 0;
  for (std::size_t d = 0; d < p.dim; ++d)
    if (box.hi[d] > box.lo[d]) volume *= box.hi[d] - box.lo[d], ++axes;
  if (axes == 0) return 0;
  const double unit_ball[] = {2.0, 3.14159265358979323846, 4.18879020478639098462};  // 2, pi, 4 pi / 3
  const double per_particle = volume / (unit_ball[axes - 1] * static_cast<double>(p.n));
  return 1.2 * std::pow(static_cast<double>(k + 1) * per_particle, 1.0 / static_cast<double>(axes));
}

namespace {

// The distance from source `self` to its k-th nearest other source, from radius queries on a
// grid: everything within a radius is found, so once k others lie within it the k-th nearest
// is among them. The radius doubles until they do (at worst the whole set, which holds k
// others since init checked k <= n - 1).
double kth_distance_on_grid(const GridSearch &grid, const ifpm_particles &p, index_t self, std::size_t k,
                            double radius, std::vector<double> &dist2) {
  const double *xi = &p.positions[std::size_t{self} * p.dim];
  for (;; radius *= 2) {
    grid.squared_distances_within(xi, radius, self, dist2);
    if (dist2.size() < k) continue;
    std::nth_element(dist2.begin(), dist2.begin() + static_cast<std::ptrdiff_t>(k - 1), dist2.end());
    return std::sqrt(dist2[k - 1]);
  }
}

}  // namespace

std::vector<double> target_smoothing_lengths(const Approximator &a, const ifpm_particles &sorted,
                                             const NeighbourSearch *nearest, const GridSearch *grid,
                                             double grid_radius, const double *target_xs,
                                             const index_t *target_self, std::size_t m) {
  const std::size_t k = a.settings.support_neighbours;
  const ifpm_kernel &kernel = *a.kernel;
  const double scale = a.settings.support_factor / kernel.type->support_q;
  std::vector<double> lengths(m);
  constexpr std::size_t chunk = 2048;
  std::atomic<bool> out_of_memory{false};
#pragma omp parallel num_threads(thread_count(a.settings, (m + chunk - 1) / chunk))
  {
    IndexList index;
    std::vector<double> dist2;
#pragma omp for schedule(dynamic, 1)
    for (std::size_t first = 0; first < m; first += chunk) {
      if (out_of_memory.load(std::memory_order_relaxed)) continue;
      try {  // no exception may cross the OpenMP region
        for (std::size_t t = first; t < std::min(m, first + chunk); ++t) {
          const index_t self = target_self ? target_self[t] : static_cast<index_t>(t);
          if (k > 0) {
            double distance;
            if (grid && self != no_source) {
              distance = kth_distance_on_grid(*grid, sorted, self, k, grid_radius, dist2);
            } else {
              if (self != no_source)
                nearest->nearest_of(self, k, index, dist2);
              else
                nearest->nearest(&target_xs[t * sorted.dim], k, SIZE_MAX, index, dist2);
              distance = std::sqrt(dist2.back());
            }
            lengths[t] = distance > 0 ? scale * distance : kernel.h;
          } else if (self != no_source) {
            lengths[t] = sorted.smoothing_lengths[self];
          } else {
            nearest->nearest(&target_xs[t * sorted.dim], 1, SIZE_MAX, index, dist2);
            lengths[t] = sorted.smoothing_lengths[index[0]];
          }
        }
      } catch (...) {
        out_of_memory.store(true);
      }
    }
  }
  if (out_of_memory.load()) throw std::bad_alloc();
  return lengths;
}

}  // namespace ifpm
