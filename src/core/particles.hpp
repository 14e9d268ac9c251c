// The particle set behind the opaque ifpm_particles handle.
#ifndef IFPM_CORE_PARTICLES_HPP
#define IFPM_CORE_PARTICLES_HPP

#include <cstddef>
#include <vector>

#include "core/large_memory.hpp"
#include "core/periodic_box.hpp"

#include <ifpm/ifpm_particles.h>

namespace ifpm {
// Arrays as long as the particles: on huge pages from 2 MB on (large_memory.hpp). A std::vector
// of the default allocator that large is mapped afresh by malloc at every allocation (above its
// mmap threshold, at most 32 MB) and faulted in 4 KB at a time, at every re-init
// (doc/benchmarks.md, "Init memory").
using ParticleValues = std::vector<double, large_allocator<double>>;
}  // namespace ifpm

struct ifpm_particles {
  std::size_t dim;
  std::size_t n;
  ifpm::ParticleValues positions;  // n*dim, point-major
  ifpm::ParticleValues volumes;    // n
  ifpm::ParticleValues smoothing_lengths;  // n, or empty: kernel methods use the kernel's h
  ifpm::PeriodicBox box;                   // no periodic axis unless set
};

#endif
