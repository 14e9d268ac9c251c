// C API of particle sets: argument checks, then plain copies.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "approx/number_density.hpp"
#include "approx/periodic_images.hpp"
#include "core/checks.hpp"
#include "core/guard.hpp"
#include "core/particles.hpp"
#include "kernels/kernel.hpp"

using ifpm::guarded;

extern "C" {

IFPM_API ifpm_particles *ifpm_particles_alloc(size_t dim, size_t n) {
  return ifpm::guarded_alloc<ifpm_particles>("ifpm_particles_alloc", [&]() -> ifpm_particles * {
    if (!ifpm::valid_dim(dim)) {
      IFPM_RAISE(IFPM_EINVAL, "ifpm_particles_alloc: dim is %zu, must be 1, 2 or 3", dim);
      return nullptr;
    }
    if (n == 0) {
      IFPM_RAISE(IFPM_EINVAL, "ifpm_particles_alloc: n is 0");
      return nullptr;
    }
    if (n > ((size_t)-1) / (3 * sizeof(double))) {
      IFPM_RAISE(IFPM_ENOMEM, "ifpm_particles_alloc: n = %zu is too large", n);
      return nullptr;
    }
    auto *p = new ifpm_particles{dim, n, {}, {}, {}, {}};
    try {
      p->positions.assign(n * dim, 0.0);
      p->volumes.assign(n, 1.0);
    } catch (...) {
      delete p;
      throw;
    }
    return p;
  });
}

IFPM_API void ifpm_particles_free(ifpm_particles *p) { delete p; }

IFPM_API size_t ifpm_particles_dim(const ifpm_particles *p) { return p ? p->dim : 0; }

IFPM_API size_t ifpm_particles_size(const ifpm_particles *p) { return p ? p->n : 0; }

IFPM_API int ifpm_particles_set_positions(ifpm_particles *p, const double *x) {
  static const char *fn = "ifpm_particles_set_positions";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    IFPM_REQUIRE_NONNULL(fn, x);
    if (int rc = ifpm::check_finite_points(fn, "x", x, p->n, p->dim)) return rc;
    std::copy(x, x + p->n * p->dim, p->positions.begin());
    p->box.wrap_points(p->positions.data(), p->n, p->dim);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_set_volumes(ifpm_particles *p, const double *v) {
  static const char *fn = "ifpm_particles_set_volumes";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    IFPM_REQUIRE_NONNULL(fn, v);
    for (size_t i = 0; i < p->n; ++i)
      if (!(std::isfinite(v[i]) && v[i] > 0))
        return IFPM_RAISE(IFPM_EDOM, "%s: v[%zu] is %g, must be finite and > 0", fn, i, v[i]);
    std::copy(v, v + p->n, p->volumes.begin());
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_volumes_uniform(ifpm_particles *p, double v) {
  static const char *fn = "ifpm_particles_volumes_uniform";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    if (!(std::isfinite(v) && v > 0))
      return IFPM_RAISE(IFPM_EDOM, "%s: v is %g, must be finite and > 0", fn, v);
    std::fill(p->volumes.begin(), p->volumes.end(), v);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_volumes_voronoi1d(ifpm_particles *p, double lo, double hi) {
  static const char *fn = "ifpm_particles_volumes_voronoi1d";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    if (p->dim != 1) return IFPM_RAISE(IFPM_EINVAL, "%s: p has dim %zu, must be 1", fn, p->dim);
    if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi))
      return IFPM_RAISE(IFPM_EDOM, "%s: [lo, hi] = [%g, %g] is not a finite interval", fn, lo, hi);
    const ifpm::ParticleValues &x = p->positions;
    for (size_t i = 0; i < p->n; ++i)
      if (x[i] < lo || x[i] > hi)
        return IFPM_RAISE(IFPM_EDOM, "%s: x[%zu] = %g lies outside [%g, %g]", fn, i, x[i], lo, hi);
    // Sort indices by position (ties by index) and give each particle the half-gaps to its
    // sorted neighbours, the outermost ones reaching to the ends of the interval.
    std::vector<size_t> order(p->n);
    std::iota(order.begin(), order.end(), size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return x[a] < x[b]; });
    ifpm::ParticleValues cell(p->n);
    for (size_t k = 0; k < p->n; ++k) {
      const double left = k == 0 ? lo : 0.5 * (x[order[k - 1]] + x[order[k]]);
      const double right = k + 1 == p->n ? hi : 0.5 * (x[order[k]] + x[order[k + 1]]);
      cell[order[k]] = right - left;
      if (!(cell[order[k]] > 0))
        return IFPM_RAISE(IFPM_EDOM, "%s: particle %zu has an empty Voronoi cell (coincident particles)",
                          fn, order[k]);
    }
    p->volumes = std::move(cell);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_set_smoothing_lengths(ifpm_particles *p, const double *h) {
  static const char *fn = "ifpm_particles_set_smoothing_lengths";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    if (h == nullptr) {
      ifpm::ParticleValues().swap(p->smoothing_lengths);
      return IFPM_SUCCESS;
    }
    // W ~ 1/h^dim, its gradient 1/h^(dim+1) and its Hessian 1/h^(dim+2) must stay finite, and
    // so must their reciprocals in the moment systems.
    const double power = static_cast<double>(p->dim + 2);
    for (size_t i = 0; i < p->n; ++i) {
      const double scaled = std::isfinite(h[i]) && h[i] > 0 ? std::pow(h[i], power) : 0.0;
      if (!(scaled >= 1e-300 && scaled <= 1e300))
        return IFPM_RAISE(IFPM_EDOM, "%s: h[%zu] is %g, must be finite and > 0 with h^%zu in [1e-300, 1e300]", fn,
                          i, h[i], p->dim + 2);
    }
    p->smoothing_lengths.assign(h, h + p->n);
    return IFPM_SUCCESS;
  });
}

IFPM_API const double *ifpm_particles_smoothing_lengths(const ifpm_particles *p) {
  return p && !p->smoothing_lengths.empty() ? p->smoothing_lengths.data() : nullptr;
}

IFPM_API int ifpm_particles_volumes_from_density(ifpm_particles *p, const ifpm_kernel *k) {
  static const char *fn = "ifpm_particles_volumes_from_density";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    IFPM_REQUIRE_NONNULL(fn, k);
    if (k->dim != p->dim)
      return IFPM_RAISE(IFPM_EBADLEN, "%s: kernel has dim %zu, particles %zu", fn, k->dim, p->dim);
    if (int rc = ifpm::check_reach(p->box, p->dim, ifpm::widest_density_support(*p, *k), fn)) return rc;
    ifpm::ParticleValues volumes = ifpm::density_volumes(*p, *k);
    for (size_t i = 0; i < p->n; ++i)
      if (!(std::isfinite(volumes[i]) && volumes[i] > 0))
        return IFPM_RAISE(IFPM_EDOM, "%s: the volume of particle %zu is %g (number density out of range)", fn, i,
                          volumes[i]);
    p->volumes = std::move(volumes);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_concentration_gradient(const ifpm_particles *p, const ifpm_kernel *k, double spacing,
                                                   double *grad) {
  static const char *fn = "ifpm_particles_concentration_gradient";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    IFPM_REQUIRE_NONNULL(fn, k);
    IFPM_REQUIRE_NONNULL(fn, grad);
    if (k->dim != p->dim)
      return IFPM_RAISE(IFPM_EBADLEN, "%s: kernel has dim %zu, particles %zu", fn, k->dim, p->dim);
    if (!(std::isfinite(spacing) && spacing > 0))
      return IFPM_RAISE(IFPM_EINVAL, "%s: spacing is %g, must be finite and > 0", fn, spacing);
    if (int rc = ifpm::check_reach(p->box, p->dim, ifpm::widest_density_support(*p, *k), fn)) return rc;
    const ifpm::ParticleValues gradient = ifpm::concentration_gradient(*p, *k, spacing);
    for (size_t i = 0; i < gradient.size(); ++i)
      if (!std::isfinite(gradient[i]))
        return IFPM_RAISE(IFPM_EDOM, "%s: the gradient at particle %zu is not finite", fn, i / p->dim);
    std::copy(gradient.begin(), gradient.end(), grad);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_particles_set_periodic(ifpm_particles *p, unsigned axes, const double *lo, const double *hi) {
  static const char *fn = "ifpm_particles_set_periodic";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, p);
    if (axes >> p->dim)
      return IFPM_RAISE(IFPM_EINVAL, "%s: axes = 0x%x has a bit at or above dim %zu", fn, axes, p->dim);
    ifpm::PeriodicBox box;
    box.axes = axes;
    if (axes != 0) {
      IFPM_REQUIRE_NONNULL(fn, lo);
      IFPM_REQUIRE_NONNULL(fn, hi);
    }
    for (size_t d = 0; d < p->dim; ++d) {
      if (!box.periodic(d)) continue;
      if (!(std::isfinite(lo[d]) && std::isfinite(hi[d]) && lo[d] < hi[d] && std::isfinite(hi[d] - lo[d])))
        return IFPM_RAISE(IFPM_EINVAL, "%s: axis %zu: [lo, hi) = [%g, %g) is not a finite interval with lo < hi", fn,
                          d, lo[d], hi[d]);
      box.lo[d] = lo[d];
      box.hi[d] = hi[d];
    }
    p->box = box;
    p->box.wrap_points(p->positions.data(), p->n, p->dim);
    return IFPM_SUCCESS;
  });
}

IFPM_API unsigned ifpm_particles_periodic(const ifpm_particles *p, double *lo, double *hi) {
  if (!p) return 0;
  for (size_t d = 0; d < p->dim; ++d) {
    if (lo) lo[d] = p->box.periodic(d) ? p->box.lo[d] : 0.0;
    if (hi) hi[d] = p->box.periodic(d) ? p->box.hi[d] : 0.0;
  }
  return p->box.axes;
}

IFPM_API const double *ifpm_particles_positions(const ifpm_particles *p) {
  return p ? p->positions.data() : nullptr;
}

IFPM_API const double *ifpm_particles_volumes(const ifpm_particles *p) {
  return p ? p->volumes.data() : nullptr;
}

}  // extern "C"
