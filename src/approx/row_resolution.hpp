// Whether a row's gradient is resolved: the test FPM and IFPM apply to every row they write,
// whatever the condition estimate of its system said (doc/stability.md, "Resolved rows").
//
// The systems are equilibrated by a power of two per direction, so that a genuinely anisotropic
// set (spacing 1 along, 1e-6 across) is solved as exactly as an isotropic one. The same scaling
// lifts offsets that are nothing but the rounding of the coordinates (particles squeezed onto a
// line by a flow), and the estimate then sees a regular system. The weights see it: a direction
// spread over s has gradient weights of about 1/s. Two measures of a row's gradient weights g_j,
// with G = max_d sum_j |g_jd| over the weights of f (the weights of f_j - f_ref, and f_ref's own,
// minus their sum, which at most doubles G: the bound used is twice the former) and r the row's
// radius (FPM: its support; IFPM: the distance to its farthest stencil point):
//  - amplification G r: the gradient's error from f's rounding (eps |f|) is eps |f| G, which is
//    eps G r in units of |f| / r, the largest gradient a field of size |f| can have on a
//    support of radius r. A row above COND_MAX amplifies rounding as a system above COND_MAX
//    does, and counts as degenerate as such a system would.
//  - position error eps G (|x_i|_inf + r): the positions carry a rounding error of eps |x| each
//    (every x_j lies within r of x_i), which a linear field's gradient feels as a relative error
//    of at most this. A direction whose spread s is comparable to eps |x| gives a relative error
//    of order 1: the direction is not resolved. The limit is 1 / sqrt(COND_MAX) (1e-4): a
//    direction counts as resolved when its spread is at least sqrt(COND_MAX) rounding errors,
//    the margin of the truncated fallback, which keeps singular values above s_max / sqrt(COND_MAX).
// Both are a few operations per row on sums the writer forms anyway (RowMagnitudes).
#ifndef IFPM_APPROX_ROW_RESOLUTION_HPP
#define IFPM_APPROX_ROW_RESOLUTION_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace ifpm {

class GradientLimits {
 public:
  explicit GradientLimits(double cond_max)
      : amplification_max_(cond_max), position_error_max_(1.0 / std::sqrt(cond_max)) {}

  // Whether a row at x (dim coordinates) of radius `radius` whose differenced gradient weights
  // sum to `gradient_sum` (the largest over the components; not finite: not resolved) is resolved.
  [[gnu::always_inline]] bool resolved(double gradient_sum, double radius, const double *x, std::size_t dim) const {
    double magnitude = 0;
    for (std::size_t d = 0; d < dim; ++d) magnitude = std::max(magnitude, std::fabs(x[d]));
    const double gain = 2 * gradient_sum;  // G, the reference's weight included
    const double amplification = gain * radius;
    const double position_error = std::numeric_limits<double>::epsilon() * gain * (magnitude + radius);
    return amplification <= amplification_max_ && position_error <= position_error_max_;
  }

 private:
  double amplification_max_, position_error_max_;
};

}  // namespace ifpm

#endif
