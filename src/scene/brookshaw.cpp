// SPH's Laplacian after Brookshaw (1985): the kernel-gradient form of a second difference,
//   lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,   r_ij = x_i - x_j.
// Positive weights (W decreases along r), so stable; inconsistent where the kernel's support
// is truncated (faces) or the particles are disordered. Also the apply loop of every pair form.
#include <algorithm>

#include "kernels/kernel.hpp"
#include "scene/pair_laplacian.hpp"

namespace ifpm::scene {

void PairLaplacian::apply(const double *u, double *lap) const {
  const std::size_t n = offsets.size() - 1;
  // Rows are independent: any thread count gives the same sums. Small sets stay serial.
#pragma omp parallel for schedule(static) if (n >= 4096)
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (std::size_t e = offsets[i]; e < offsets[i + 1]; ++e) sum += weights[e] * (u[neighbours[e]] - u[i]);
    lap[i] = sum;
  }
}

double PairLaplacian::largest_diagonal(const std::vector<bool> *fixed) const {
  double largest = 0;
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    if (fixed && (*fixed)[i]) continue;
    double diagonal = 0;
    for (std::size_t e = offsets[i]; e < offsets[i + 1]; ++e) diagonal += weights[e];
    largest = std::max(largest, diagonal);
  }
  return largest;
}

PairLaplacian brookshaw_laplacian(const ParticleLayout &layout, const ifpm_kernel *kernel) {
  const std::size_t n = layout.n, dim = layout.dim;
  const auto search = make_radius_search(layout.positions.data(), n, dim, kernel->support);
  PairLaplacian pairs;
  pairs.offsets.reserve(n + 1);
  std::vector<index_t> neighbours;
  for (std::size_t i = 0; i < n; ++i) {
    const double *xi = &layout.positions[i * dim];
    search->within(xi, kernel->support, neighbours);
    for (index_t j : neighbours) {
      double r[3], grad[3], r2 = 0, r_dot_grad = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        r[d] = xi[d] - layout.positions[j * dim + d];
        r2 += r[d] * r[d];
      }
      if (!(r2 > 0)) continue;  // i itself, or a coincident particle: no difference to take
      kernel->eval(r, grad);
      for (std::size_t d = 0; d < dim; ++d) r_dot_grad += r[d] * grad[d];
      const double weight = -2.0 * layout.volumes[j] * r_dot_grad / r2;
      if (!(weight > 0)) continue;  // the support's edge
      pairs.neighbours.push_back(j);
      pairs.weights.push_back(weight);
    }
    pairs.offsets.push_back(pairs.neighbours.size());
  }
  return pairs;
}

}  // namespace ifpm::scene
