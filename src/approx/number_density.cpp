// The number density n_i = sum_j W(x_i - x_j; h_i) and the volumes 1 / n_i it implies, the SPH
// way of giving volumes to points that come without them (mesh nodes, scattered data). Each
// particle's sum depends on that particle alone, so the result is the same for any thread count.
#include "approx/number_density.hpp"

#include <algorithm>
#include <atomic>
#include <memory>
#include <new>

#include "approx/periodic_images.hpp"
#include "neighbours/search.hpp"

namespace ifpm {

double widest_density_support(const ifpm_particles &p, const ifpm_kernel &kernel) {
  const ParticleValues &h = p.smoothing_lengths;
  return h.empty() ? kernel.support : kernel.type->support_q * *std::max_element(h.begin(), h.end());
}

ParticleValues density_volumes(const ifpm_particles &p, const ifpm_kernel &kernel) {
  const std::size_t n = p.n, dim = p.dim;
  const ParticleValues &h = p.smoothing_lengths;
  if (p.box.axes != 0) {  // the sums across the faces: the particles' rows on their images
    const PeriodicImages images = periodic_images(p, widest_density_support(p, kernel));
    ParticleValues volumes = density_volumes(images.particles, kernel);
    volumes.resize(n);
    return volumes;
  }
  std::unique_ptr<RadiusSearch> search;
  if (h.empty()) {
    search = make_radius_search(p.positions.data(), n, dim, kernel.support);
  } else {
    const auto [smallest, largest] = std::minmax_element(h.begin(), h.end());
    search = make_variable_radius_search(p.positions.data(), n, dim, kernel.type->support_q * *smallest,
                                         kernel.type->support_q * *largest);
  }
  ParticleValues volumes(n);
  std::atomic<bool> out_of_memory{false};
#pragma omp parallel
  {
    IndexList neighbours;
#pragma omp for schedule(dynamic, 1024)
    for (std::size_t i = 0; i < n; ++i) {
      if (out_of_memory.load(std::memory_order_relaxed)) continue;
      const ifpm_kernel own = h.empty() ? kernel : make_kernel(kernel.type, dim, h[i]);
      const double *xi = &p.positions[i * dim];
      try {  // no exception may cross the OpenMP region
        search->within(xi, own.support, neighbours);
      } catch (...) {
        out_of_memory.store(true);
        continue;
      }
      double density = 0;
      for (index_t j : neighbours) {
        double r[3];
        for (std::size_t d = 0; d < dim; ++d) r[d] = xi[d] - p.positions[j * dim + d];
        density += own.eval(r, nullptr);
      }
      volumes[i] = 1.0 / density;  // density >= W(0) > 0: i is its own neighbour
    }
  }
  if (out_of_memory.load()) throw std::bad_alloc();
  return volumes;
}

}  // namespace ifpm
