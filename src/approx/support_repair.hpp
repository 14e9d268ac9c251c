// FPM's support repair sequence (fpm.cpp), shared with libifpm_mpi, whose halos must hold the
// widest support a repaired particle may read.
#ifndef IFPM_APPROX_SUPPORT_REPAIR_HPP
#define IFPM_APPROX_SUPPORT_REPAIR_HPP

namespace ifpm {

// A support that fails is retried this factor wider, at most this often.
constexpr double support_widening = 1.25;
constexpr int max_support_widenings = 8;

// The widest support tried, in units of the particle's own: 1.25^8 = 5.96.
constexpr double widest_support_factor() {
  double factor = 1;
  for (int w = 0; w < max_support_widenings; ++w) factor *= support_widening;
  return factor;
}

}  // namespace ifpm

#endif
