// Particle volumes from the kernel's number density (ifpm_particles_volumes_from_density).
// In approx, not kernels: like SPH it sums a kernel over a neighbour search, and kernels sit
// beside neighbours, below approx (tools/check_layers.py).
#ifndef IFPM_APPROX_NUMBER_DENSITY_HPP
#define IFPM_APPROX_NUMBER_DENSITY_HPP

#include <vector>

#include "core/particles.hpp"
#include "kernels/kernel.hpp"

namespace ifpm {

// V_i = 1 / sum_j W(x_i - x_j; h_i) over the particles within i's support, i included; h_i is
// the particle's smoothing length if the set has them, else the kernel's. May throw
// std::bad_alloc; a volume may be +Inf when the kernel's norm underflows (the caller checks).
// On a periodic set the sums run over the particles' images (periodic_images.hpp); the caller
// checks that widest_density_support() is below half a period.
ParticleValues density_volumes(const ifpm_particles &p, const ifpm_kernel &kernel);

// Lind et al. (2012)'s concentration gradient for particle shifting, n*dim values:
//   grad C_i = sum_j V_j (1 + R (W_ij / W(spacing))^4) grad W(x_i - x_j; h_i), R = 0.2,
// the anti-clumping term making pairs closer than the spacing repel. Same supports, images
// and exceptions as density_volumes().
ParticleValues concentration_gradient(const ifpm_particles &p, const ifpm_kernel &kernel, double spacing);

// The widest support of those sums: the kernel's, or the largest of the particles' own.
double widest_density_support(const ifpm_particles &p, const ifpm_kernel &kernel);

}  // namespace ifpm

#endif
