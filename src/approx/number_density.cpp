// The number density n_i = sum_j W(x_i - x_j; h_i) and the volumes 1 / n_i it implies, the SPH
// way of giving volumes to points that come without them (mesh nodes, scattered data). Each
// particle's sum depends on that particle alone, so the result is the same for any thread count.
#include "approx/number_density.hpp"

#include <algorithm>
#include <atomic>
#include <memory>
#include <new>
#include <type_traits>

#include "approx/periodic_images.hpp"
#include "kernels/shapes.hpp"
#include "neighbours/search.hpp"

namespace ifpm {


namespace {

// Calls row(i, own kernel, neighbours) for every particle, in parallel; the sums of each row
// depend on that particle alone, so the result is the same for any thread count.
template <typename Row>
void for_each_row(const ifpm_particles &p, const ifpm_kernel &kernel, Row row) {
  const std::size_t n = p.n, dim = p.dim;
  const ParticleValues &h = p.smoothing_lengths;
  std::unique_ptr<RadiusSearch> search;
  if (h.empty()) {
    search = make_radius_search(p.positions.data(), n, dim, kernel.support);
  } else {
    const auto [smallest, largest] = std::minmax_element(h.begin(), h.end());
    search = make_variable_radius_search(p.positions.data(), n, dim, kernel.type->support_q * *smallest,
                                         kernel.type->support_q * *largest);
  }
  std::atomic<bool> out_of_memory{false};
#pragma omp parallel
  {
    IndexList neighbours;
#pragma omp for schedule(dynamic, 1024)
    for (std::size_t i = 0; i < n; ++i) {
      if (out_of_memory.load(std::memory_order_relaxed)) continue;
      const ifpm_kernel own = h.empty() ? kernel : make_kernel(kernel.type, dim, h[i]);
      try {  // no exception may cross the OpenMP region
        search->within(&p.positions[i * dim], own.support, neighbours);
      } catch (...) {
        out_of_memory.store(true);
        continue;
      }
      row(i, own, neighbours);
    }
  }
  if (out_of_memory.load()) throw std::bad_alloc();
}

}  // namespace

ParticleValues density_volumes(const ifpm_particles &p, const ifpm_kernel &kernel) {
  const std::size_t n = p.n, dim = p.dim;
  if (p.box.axes != 0) {  // the sums across the faces: the particles' rows on their images,
    // without the tie ranks (a sum over the support does not depend on its order of ties)
    const PeriodicImages images = periodic_images(p, widest_density_support(p, kernel), false);
    ParticleValues volumes = density_volumes(images.particles, kernel);
    volumes.resize(n);
    return volumes;
  }
  ParticleValues volumes(n);
  for_each_row(p, kernel, [&](std::size_t i, const ifpm_kernel &own, const IndexList &neighbours) {
    const double *xi = &p.positions[i * dim];
    double density = 0;
    for (index_t j : neighbours) {
      double r[3];
      for (std::size_t d = 0; d < dim; ++d) r[d] = xi[d] - p.positions[j * dim + d];
      density += own.eval(r, nullptr);
    }
    volumes[i] = 1.0 / density;  // density >= W(0) > 0: i is its own neighbour
  });
  return volumes;
}

ParticleValues concentration_gradient(const ifpm_particles &p, const ifpm_kernel &kernel, double spacing) {
  constexpr double clumping = 0.2;  // Lind et al.'s R, with their exponent 4
  const std::size_t n = p.n, dim = p.dim;
  if (p.box.axes != 0) {
    const PeriodicImages images = periodic_images(p, widest_density_support(p, kernel), false);
    ParticleValues gradient = concentration_gradient(images.particles, kernel, spacing);
    gradient.resize(n * dim);
    return gradient;
  }
  ParticleValues gradient(n * dim, 0.0);
  // The inner loop compiled per dimension and polynomial shape (the shape inlined): the sums
  // run at every stage of a flow.
  const auto rows = [&](auto dimension, const auto &shape) {
    constexpr std::size_t DIM = decltype(dimension)::value;
    for_each_row(p, kernel, [&](std::size_t i, const ifpm_kernel &own, const IndexList &neighbours) {
      const double *xi = &p.positions[i * DIM];
      double at_spacing[DIM] = {spacing};
      const double reference = own.eval_in<DIM>(shape, at_spacing, nullptr);
      const double inverse_reference = reference > 0 ? 1 / reference : 0.0;
      double sum[DIM] = {};
      for (index_t j : neighbours) {
        if (j == i) continue;
        double r[DIM], grad[DIM];
        for (std::size_t d = 0; d < DIM; ++d) r[d] = xi[d] - p.positions[j * DIM + d];
        const double ratio = own.eval_in<DIM>(shape, r, grad) * inverse_reference;
        const double ratio2 = ratio * ratio;
        const double weight = p.volumes[j] * (1 + clumping * ratio2 * ratio2);
        for (std::size_t d = 0; d < DIM; ++d) sum[d] += weight * grad[d];
      }
      for (std::size_t d = 0; d < DIM; ++d) gradient[i * DIM + d] = sum[d];
    });
  };
  with_shape(kernel.type, [&](const auto &shape) {
    switch (dim) {
      case 1: rows(std::integral_constant<std::size_t, 1>{}, shape); break;
      case 2: rows(std::integral_constant<std::size_t, 2>{}, shape); break;
      default: rows(std::integral_constant<std::size_t, 3>{}, shape); break;
    }
  });
  return gradient;
}

double widest_density_support(const ifpm_particles &p, const ifpm_kernel &kernel) {
  const ParticleValues &h = p.smoothing_lengths;
  return h.empty() ? kernel.support : kernel.type->support_q * *std::max_element(h.begin(), h.end());
}

}  // namespace ifpm
