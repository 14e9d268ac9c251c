// SPH's Laplacian after Brookshaw (1985): the kernel-gradient form of a second difference,
//   lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,   r_ij = x_i - x_j.
// Positive weights (W decreases along r), so stable; inconsistent where the kernel's support
// is truncated (faces) or the particles are disordered. Also the apply loop of every pair form.
#include <algorithm>
#include <memory>

#include "kernels/kernel.hpp"
#include "operators/pair_laplacian.hpp"

namespace ifpm {

void PairLaplacian::apply(const double *u, double *lap, int threads) const {
  const std::size_t n = rows();
  (void)threads;  // unused without OpenMP
#pragma omp parallel for schedule(static) if (n >= 4096) num_threads(threads)
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (std::size_t e = offsets[i]; e < offsets[i + 1]; ++e) sum += weights[e] * (u[neighbours[e]] - u[i]);
    lap[i] = sum;
  }
}

PairLaplacian brookshaw_laplacian(const LaplacianPoints &points, const ifpm_kernel &kernel) {
  const std::size_t dim = points.dim;
  std::unique_ptr<RadiusSearch> search;
  if (points.row_h) {
    const auto [smallest, largest] = std::minmax_element(points.row_h, points.row_h + points.rows);
    search = make_variable_radius_search(points.positions, points.n, dim, kernel.type->support_q * *smallest,
                                         kernel.type->support_q * *largest);
  } else {
    search = make_radius_search(points.positions, points.n, dim, kernel.support);
  }
  PairLaplacian pairs;
  pairs.offsets.reserve(points.rows + 1);
  IndexList neighbours;
  for (std::size_t i = 0; i < points.rows; ++i) {
    const double *xi = &points.positions[i * dim];
    const ifpm_kernel own = points.row_h ? make_kernel(kernel.type, dim, points.row_h[i]) : kernel;
    search->within(xi, own.support, neighbours);
    for (index_t j : neighbours) {
      double r[3], grad[3], r2 = 0, r_dot_grad = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        r[d] = xi[d] - points.positions[j * dim + d];
        r2 += r[d] * r[d];
      }
      if (!(r2 > 0)) continue;  // i itself, or a coincident particle: no difference to take
      own.eval(r, grad);
      for (std::size_t d = 0; d < dim; ++d) r_dot_grad += r[d] * grad[d];
      const double weight = -2.0 * points.volumes[j] * r_dot_grad / r2;
      if (!(weight > 0)) continue;  // the support's edge
      pairs.neighbours.push_back(j);
      pairs.weights.push_back(weight);
    }
    pairs.offsets.push_back(pairs.neighbours.size());
  }
  return pairs;
}

}  // namespace ifpm
