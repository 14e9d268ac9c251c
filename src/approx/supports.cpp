// Supports that fit the cloud. With one smoothing length for all particles a kernel method is
// accurate only where the cloud is nearly uniform; SPH codes instead adapt h_i to a neighbour
// count, which is what SUPPORT_NEIGHBOURS does: h_i from the distance to the k-th nearest
// neighbour, so a graded set gets small supports where it is fine and large ones where it is
// coarse, with about the same neighbour count everywhere.
#include "approx/supports.hpp"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <new>

namespace ifpm {

bool has_target_smoothing_lengths(const ifpm_approx &a, const ifpm_particles &p) {
  return a.type->needs_kernel && (a.settings.support_neighbours > 0 || !p.smoothing_lengths.empty());
}

std::vector<double> target_smoothing_lengths(const ifpm_approx &a, const ifpm_particles &sorted,
                                             const NeighbourSearch &nearest, const double *target_xs,
                                             const index_t *target_self, std::size_t m) {
  const std::size_t k = a.settings.support_neighbours;
  const ifpm_kernel &kernel = *a.kernel;
  const double scale = a.settings.support_factor / kernel.type->support_q;
  std::vector<double> lengths(m);
  constexpr std::size_t chunk = 2048;
  std::atomic<bool> out_of_memory{false};
#pragma omp parallel num_threads(thread_count(a.settings, (m + chunk - 1) / chunk))
  {
    std::vector<index_t> index;
    std::vector<double> dist2;
#pragma omp for schedule(dynamic, 1)
    for (std::size_t first = 0; first < m; first += chunk) {
      if (out_of_memory.load(std::memory_order_relaxed)) continue;
      try {  // no exception may cross the OpenMP region
        for (std::size_t t = first; t < std::min(m, first + chunk); ++t) {
          const index_t self = target_self ? target_self[t] : static_cast<index_t>(t);
          if (k > 0) {
            if (self != no_source)
              nearest.nearest_of(self, k, index, dist2);
            else
              nearest.nearest(&target_xs[t * sorted.dim], k, SIZE_MAX, index, dist2);
            const double distance = std::sqrt(dist2.back());
            lengths[t] = distance > 0 ? scale * distance : kernel.h;
          } else if (self != no_source) {
            lengths[t] = sorted.smoothing_lengths[self];
          } else {
            nearest.nearest(&target_xs[t * sorted.dim], 1, SIZE_MAX, index, dist2);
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
