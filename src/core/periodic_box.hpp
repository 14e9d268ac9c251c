// A particle set's periodic box: on the axes it makes periodic, a position is known modulo the
// period hi - lo and is stored in [lo, hi). Distances across the box are the minimum image,
// which init realises with the particles' images (approx/periodic_images.hpp).
#ifndef IFPM_CORE_PERIODIC_BOX_HPP
#define IFPM_CORE_PERIODIC_BOX_HPP

#include <cmath>
#include <cstddef>

namespace ifpm {

struct PeriodicBox {
  unsigned axes = 0;  // bit d: axis d is periodic
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};

  bool periodic(std::size_t d) const { return (axes >> d) & 1u; }
  double period(std::size_t d) const { return hi[d] - lo[d]; }

  // x on axis d taken into [lo, hi) (unchanged on an axis that is not periodic).
  double wrap(std::size_t d, double x) const {
    if (!periodic(d) || (x >= lo[d] && x < hi[d])) return x;
    const double length = period(d);
    double wrapped = lo[d] + std::fmod(x - lo[d], length);
    if (wrapped < lo[d]) wrapped += length;
    if (!(wrapped < hi[d])) wrapped = lo[d];  // rounding put it on the upper face
    return wrapped;
  }
  // n points (dim coordinates each) wrapped in place.
  void wrap_points(double *x, std::size_t n, std::size_t dim) const {
    if (axes == 0) return;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t d = 0; d < dim; ++d) x[i * dim + d] = wrap(d, x[i * dim + d]);
  }
};

}  // namespace ifpm

#endif
