// The particle set behind the opaque ifpm_particles handle.
#ifndef IFPM_CORE_PARTICLES_HPP
#define IFPM_CORE_PARTICLES_HPP

#include <cstddef>
#include <vector>

#include <ifpm/ifpm_particles.h>

struct ifpm_particles {
  std::size_t dim;
  std::size_t n;
  std::vector<double> positions;  // n*dim, point-major
  std::vector<double> volumes;    // n
  std::vector<double> smoothing_lengths;  // n, or empty: kernel methods use the kernel's h
};

#endif
