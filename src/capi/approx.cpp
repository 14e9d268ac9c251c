// C API of approximators: every argument is checked here, once, before dispatching to the
// method (the algorithm files assume valid input).
#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <initializer_list>

#include "approx/periodic_images.hpp"
#include "capi/approx_handle.hpp"
#include "core/checks.hpp"
#include "core/guard.hpp"
#include "neighbours/bounding_box.hpp"

using ifpm::guarded;

namespace {

// The checks of IFPM_PARAM_LAPLACIAN = kind for a (set_param and init): a known value,
// HESSIAN_TRACE at order 2 only, BROOKSHAW with a kernel. Messages name fn.
int check_laplacian_setting(const char *fn, const ifpm_approx &a, double kind) {
  const int order = a.settings.order;  // set ORDER before LAPLACIAN = HESSIAN_TRACE
  if (kind == IFPM_LAPLACIAN_AUTO || kind == IFPM_LAPLACIAN_POSITIVE) return IFPM_SUCCESS;
  if (kind == IFPM_LAPLACIAN_HESSIAN_TRACE) {
    if (order == 2) return IFPM_SUCCESS;
    return IFPM_RAISE(IFPM_EINVAL, "%s: LAPLACIAN = HESSIAN_TRACE needs ORDER 2 (order 2 only), ORDER is %d",
                      fn, order);
  }
  if (kind == IFPM_LAPLACIAN_BROOKSHAW) {
    if (a.kernel) return IFPM_SUCCESS;
    return IFPM_RAISE(IFPM_EINVAL,
                      "%s: LAPLACIAN = BROOKSHAW needs a kernel, and this %s approximator has none", fn,
                      a.type->name);
  }
  return IFPM_RAISE(IFPM_EINVAL,
                    "%s: LAPLACIAN = %g, must be AUTO (0), HESSIAN_TRACE (1), POSITIVE (2) or BROOKSHAW (3)",
                    fn, kind);
}

// The largest coordinate span of the particles and the targets must have a finite square, or
// distances overflow.
bool extent_is_representable(const ifpm_particles &p, const double *targets, std::size_t m) {
  ifpm::BoundingBox box = ifpm::bounding_box(p.positions.data(), p.n, p.dim);
  if (targets) {
    const ifpm::BoundingBox target_box = ifpm::bounding_box(targets, m, p.dim);
    for (std::size_t d = 0; d < p.dim; ++d) {
      box.lo[d] = std::min(box.lo[d], target_box.lo[d]);
      box.hi[d] = std::max(box.hi[d], target_box.hi[d]);
    }
  }
  for (std::size_t d = 0; d < p.dim; ++d) {
    const double span = box.hi[d] - box.lo[d];
    if (!std::isfinite(span * span * 3.0)) return false;
  }
  return true;
}

// What a plan of a on the sources p at m targets needs beyond each argument's own checks:
// indices that fit index_t, enough particles for automatic supports, a representable span.
int check_plan(const char *fn, const ifpm_approx &a, const ifpm_particles &p, const double *targets,
               std::size_t m) {
  if (p.n >= std::numeric_limits<ifpm::index_t>::max() || m >= std::numeric_limits<ifpm::index_t>::max())
    return IFPM_RAISE(IFPM_EINVAL, "%s: %zu sources and %zu targets, at most %zu of each are supported", fn, p.n,
                      m, static_cast<std::size_t>(std::numeric_limits<ifpm::index_t>::max()) - 1);
  if (a.type->needs_kernel && a.settings.support_neighbours > p.n - 1)
    return IFPM_RAISE(IFPM_EINVAL, "%s: SUPPORT_NEIGHBOURS = %zu, but there are only %zu other particles", fn,
                      a.settings.support_neighbours, p.n - 1);
  if (!extent_is_representable(p, targets, m))
    return IFPM_RAISE(IFPM_EDOM, "%s: the particles span too large a range for squared distances", fn);
  return IFPM_SUCCESS;
}

// build_plan, and what the Laplacian keeps of the sources (copied first: a failed copy keeps the
// previous plan whole). The Laplacian setting is checked again for the order of this plan.
int init_periodic_plan(const char *fn, ifpm_approx &a, const ifpm_particles &p, const double *targets,
                       std::size_t m);

int init_plan(const char *fn, ifpm_approx &a, const ifpm_particles &p, const double *targets, std::size_t m) {
  if (int rc = check_laplacian_setting(fn, a, a.settings.laplacian)) return rc;
  if (int rc = check_plan(fn, a, p, targets, m)) return rc;
  const ifpm::LargeMemoryPool::Scope reuse_temporaries(a.init_temporaries);
  if (p.box.axes != 0) return init_periodic_plan(fn, a, p, targets, m);
  ifpm::LaplacianSources sources = ifpm::laplacian_sources(a, p, targets, m);
  if (int rc = ifpm::build_plan(a, p, targets, m, fn)) return rc;
  ifpm::set_row_lengths(sources, a.plan);
  a.laplacian.reset(std::move(sources));
  return IFPM_SUCCESS;
}

// init_plan on a periodic set: the plan built on the particles' images (approx/periodic_images.hpp)
// within a reach that covers every row, at the targets taken into the box, then read as a plan
// on the particles. A plan that read beyond the images (a repair walked far) is built again on
// images twice as wide, up to half a period. A failure after the first build (out of memory, or
// rows that read half a period away) leaves the approximator without a plan: the one it had
// was replaced by that build.
int init_periodic_plan(const char *fn, ifpm_approx &a, const ifpm_particles &p, const double *targets,
                       std::size_t m) {
  std::vector<double> wrapped;
  if (targets) {
    wrapped.assign(targets, targets + m * p.dim);
    p.box.wrap_points(wrapped.data(), m, p.dim);
  }
  const double *rows_at = targets ? wrapped.data() : nullptr;
  const std::size_t rows = targets ? m : p.n;
  ifpm::PeriodicImages images;
  if (int rc = ifpm::images_for_plan(a, p, rows_at, rows, fn, images)) return rc;
  struct RestoreWidest {
    ifpm::Settings &settings;
    ~RestoreWidest() { settings.widest_support = std::numeric_limits<double>::infinity(); }
  } restore{a.settings};
  const double widest = std::nextafter(0.5 * ifpm::smallest_period(p.box, p.dim), 0.0);
  for (bool built = false;; built = true) {
    a.settings.widest_support = images.reach;
    ifpm::LaplacianSources sources = ifpm::laplacian_sources(a, images.particles, rows_at, rows);
    int rc = ifpm::build_plan(a, images.particles, rows_at, rows, fn,
                              images.tie_rank.empty() ? nullptr : images.tie_rank.data());
    const bool replaced = rc == IFPM_SUCCESS || built;  // a.plan is a plan on images, not folded
    if (rc == IFPM_SUCCESS && !ifpm::plan_within_reach(a, images, rows_at)) {
      if (images.reach < widest) {
        images = ifpm::periodic_images(p, std::min(2 * images.reach, widest), !images.tie_rank.empty());
        continue;
      }
      rc = ifpm::check_reach(p.box, p.dim, 2 * widest, fn);
    }
    if (rc != IFPM_SUCCESS) {
      if (replaced) a.initialised = false;
      return rc;
    }
    ifpm::fold_images(a.plan, images, p.n);
    ifpm::set_row_lengths(sources, a.plan);
    if (sources.at_particles && sources.kind != IFPM_LAPLACIAN_HESSIAN_TRACE) {
      sources.image_of = std::move(images.original);
      sources.tie_rank = std::move(images.tie_rank);
      sources.originals = p.n;
      sources.reach = images.reach;
      sources.box = p.box;
    }
    a.laplacian.reset(std::move(sources));
    return IFPM_SUCCESS;
  }
}

// The checks of every Laplacian call but those of f: then its stencil, built if need be.
int laplacian_of(const char *fn, const ifpm_approx *a, const ifpm::LaplacianStencil *&stencil) {
  IFPM_REQUIRE_NONNULL(fn, a);
  if (!a->initialised) return IFPM_RAISE(IFPM_ESTATE, "%s: Laplacian before ifpm_approx_init", fn);
  if (a->laplacian.sources().kind == IFPM_LAPLACIAN_HESSIAN_TRACE) return IFPM_SUCCESS;  // stencil stays null
  if (!a->laplacian.sources().at_particles)
    return IFPM_RAISE(IFPM_EINVAL,
                      "%s: the plan evaluates at target points, and the Laplacian is defined at particles only "
                      "(use ifpm_approx_init, or init_targets with targets NULL)",
                      fn);
  stencil = &ifpm::laplacian_stencil(*a, a->laplacian);
  return IFPM_SUCCESS;
}

// For a HESSIAN_TRACE Laplacian, lap_i = sum_j t_ij (f_j - f_ref) with t_ij the diagonal Hessian
// weights: the diagonal is sum_j t_ij (the coefficient of f_i, negated, in a full init). Every
// row is consistent: order 2 is exact for quadratics wherever its system was solved.
void hessian_trace_diagonal(const ifpm_approx &a, double *diagonal, unsigned *flags) {
  const std::size_t dim = a.plan.dim, stride = ifpm::plan_components(dim, 2);
  const ifpm::index_t *rows = a.plan.targets_order();
  for (const ifpm::StencilBlock &block : a.plan.blocks)
    for (std::size_t k = 0; k < block.count; ++k) {
      double sum = 0;
      for (std::size_t e = block.offsets[k]; e < block.offsets[k + 1]; ++e)
        for (std::size_t d = 0, diagonal_entry = 0; d < dim; diagonal_entry += dim - d, ++d)
          sum += block.weights[e * stride + dim + 1 + diagonal_entry];
      if (diagonal) diagonal[rows[block.first_slot + k]] = sum;
      if (flags) flags[rows[block.first_slot + k]] = 0u;
    }
}

}  // namespace

extern "C" {

IFPM_API const ifpm_approx_type *ifpm_approx_type_by_name(const char *name) {
  if (name == nullptr) {
    IFPM_RAISE(IFPM_EINVAL, "ifpm_approx_type_by_name: name is NULL");
    return nullptr;
  }
  for (const ifpm_approx_type *type : {ifpm_approx_sph, ifpm_approx_fpm, ifpm_approx_ifpm})
    if (std::strcmp(type->name, name) == 0) return type;
  IFPM_RAISE(IFPM_EINVAL, "ifpm_approx_type_by_name: unknown method \"%.64s\" (sph, fpm, ifpm)", name);
  return nullptr;
}

IFPM_API ifpm_approx *ifpm_approx_alloc(const ifpm_approx_type *T, size_t dim, const ifpm_kernel *k) {
  static const char *fn = "ifpm_approx_alloc";
  return ifpm::guarded_alloc<ifpm_approx>(fn, [&]() -> ifpm_approx * {
    if (T == nullptr) {
      IFPM_RAISE(IFPM_EINVAL, "%s: T is NULL", fn);
      return nullptr;
    }
    if (!ifpm::valid_dim(dim)) {
      IFPM_RAISE(IFPM_EINVAL, "%s: dim is %zu, must be 1, 2 or 3", fn, dim);
      return nullptr;
    }
    if (k == nullptr && T->needs_kernel) {
      IFPM_RAISE(IFPM_EINVAL, "%s: k is NULL, and %s needs a kernel", fn, T->name);
      return nullptr;
    }
    if (k != nullptr && k->dim != dim) {
      IFPM_RAISE(IFPM_EBADLEN, "%s: kernel has dim %zu, approximator %zu", fn, k->dim, dim);
      return nullptr;
    }
    auto *a = new ifpm_approx{{T, dim, {}, {}, {}, false, {}, {}}, {}};
    if (k) a->kernel = *k;
    return a;
  });
}

IFPM_API void ifpm_approx_free(ifpm_approx *a) { delete a; }

IFPM_API void ifpm_approx_clear(ifpm_approx *a) {
  if (!a) return;
  // The plan's chunks replace the spare (an older plan's), which is freed: the approximator then
  // holds one plan's worth, resident for the next init. Nothing here allocates or throws.
  if (a->plan.arena) a->spare_arena = std::move(a->plan.arena);
  a->plan = ifpm::Plan{};
  a->laplacian.reset({});
  a->init_temporaries.release();
  a->initialised = false;
}

IFPM_API const char *ifpm_approx_name(const ifpm_approx *a) { return a ? a->type->name : nullptr; }

IFPM_API size_t ifpm_approx_dim(const ifpm_approx *a) { return a ? a->dim : 0; }

IFPM_API int ifpm_approx_set_param(ifpm_approx *a, ifpm_param key, double value) {
  static const char *fn = "ifpm_approx_set_param";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    switch (key) {
      case IFPM_PARAM_ORDER:
        if (value != 1.0 && value != 2.0)
          return IFPM_RAISE(IFPM_EINVAL, "%s: ORDER = %g, must be 1 or 2", fn, value);
        if (value == 2.0 && !a->type->differenced)  // SPH reproduces no polynomial at all
          return IFPM_RAISE(IFPM_EINVAL, "%s: ORDER = 2 is not available for %s (fpm and ifpm only)", fn,
                            a->type->name);
        a->settings.order = static_cast<int>(value);
        return IFPM_SUCCESS;
      case IFPM_PARAM_COND_MAX:
        if (!(std::isfinite(value) && value >= 1.0))
          return IFPM_RAISE(IFPM_EINVAL, "%s: COND_MAX = %g, must be finite and >= 1", fn, value);
        a->settings.cond_max = value;
        return IFPM_SUCCESS;
      case IFPM_PARAM_STENCIL_COND:
        if (!(std::isfinite(value) && value >= 1.0))
          return IFPM_RAISE(IFPM_EINVAL, "%s: STENCIL_COND = %g, must be finite and >= 1", fn, value);
        a->settings.stencil_cond = value;
        return IFPM_SUCCESS;
      case IFPM_PARAM_THREADS:
        if (!(value >= 0 && value <= 4096 && value == std::floor(value)))
          return IFPM_RAISE(IFPM_EINVAL, "%s: THREADS = %g, must be a whole number in 0..4096", fn, value);
        a->settings.threads = static_cast<int>(value);
        return IFPM_SUCCESS;
      case IFPM_PARAM_STRICT:
        if (value != 0.0 && value != 1.0)
          return IFPM_RAISE(IFPM_EINVAL, "%s: STRICT = %g, must be 0 or 1", fn, value);
        a->settings.strict = value == 1.0;
        return IFPM_SUCCESS;
      case IFPM_PARAM_LAPLACIAN:
        if (int rc = check_laplacian_setting(fn, *a, value)) return rc;
        a->settings.laplacian = static_cast<int>(value);
        return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_NEIGHBOURS:
        if (!(value >= 0 && value <= 1e9 && value == std::floor(value)))
          return IFPM_RAISE(IFPM_EINVAL, "%s: SUPPORT_NEIGHBOURS = %g, must be a whole number in 0..1e9", fn, value);
        a->settings.support_neighbours = static_cast<size_t>(value);
        return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_FACTOR:
        if (!(std::isfinite(value) && value > 1.0))
          return IFPM_RAISE(IFPM_EINVAL, "%s: SUPPORT_FACTOR = %g, must be finite and > 1", fn, value);
        a->settings.support_factor = value;
        return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_REPAIR:
        if (value != 0.0 && value != 1.0)
          return IFPM_RAISE(IFPM_EINVAL, "%s: SUPPORT_REPAIR = %g, must be 0 or 1", fn, value);
        a->settings.support_repair = value == 1.0;
        return IFPM_SUCCESS;
      case IFPM_PARAM_STENCIL_SEARCH:
        if (value != 0.0 && value != 1.0)
          return IFPM_RAISE(IFPM_EINVAL, "%s: STENCIL_SEARCH = %g, must be 0 or 1", fn, value);
        a->settings.stencil_search = value == 1.0;
        return IFPM_SUCCESS;
      case IFPM_PARAM_MAX_ENUM: break;
    }
    return IFPM_RAISE(IFPM_EINVAL, "%s: unknown parameter key %d", fn, static_cast<int>(key));
  });
}

IFPM_API int ifpm_approx_get_param(const ifpm_approx *a, ifpm_param key, double *value) {
  static const char *fn = "ifpm_approx_get_param";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    IFPM_REQUIRE_NONNULL(fn, value);
    switch (key) {
      case IFPM_PARAM_ORDER: *value = a->settings.order; return IFPM_SUCCESS;
      case IFPM_PARAM_COND_MAX: *value = a->settings.cond_max; return IFPM_SUCCESS;
      case IFPM_PARAM_STENCIL_COND: *value = a->settings.stencil_cond; return IFPM_SUCCESS;
      case IFPM_PARAM_THREADS: *value = a->settings.threads; return IFPM_SUCCESS;
      case IFPM_PARAM_STRICT: *value = a->settings.strict ? 1.0 : 0.0; return IFPM_SUCCESS;
      case IFPM_PARAM_LAPLACIAN: *value = a->settings.laplacian; return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_NEIGHBOURS: *value = static_cast<double>(a->settings.support_neighbours); return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_FACTOR: *value = a->settings.support_factor; return IFPM_SUCCESS;
      case IFPM_PARAM_SUPPORT_REPAIR: *value = a->settings.support_repair ? 1.0 : 0.0; return IFPM_SUCCESS;
      case IFPM_PARAM_STENCIL_SEARCH: *value = a->settings.stencil_search ? 1.0 : 0.0; return IFPM_SUCCESS;
      case IFPM_PARAM_MAX_ENUM: break;
    }
    return IFPM_RAISE(IFPM_EINVAL, "%s: unknown parameter key %d", fn, static_cast<int>(key));
  });
}

IFPM_API int ifpm_approx_init(ifpm_approx *a, const ifpm_particles *p) {
  static const char *fn = "ifpm_approx_init";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    IFPM_REQUIRE_NONNULL(fn, p);
    if (p->dim != a->dim)
      return IFPM_RAISE(IFPM_EBADLEN, "%s: particles have dim %zu, approximator %zu", fn, p->dim, a->dim);
    return init_plan(fn, *a, *p, nullptr, p->n);
  });
}

IFPM_API int ifpm_approx_init_targets(ifpm_approx *a, const ifpm_particles *sources, const double *targets,
                                      size_t m) {
  static const char *fn = "ifpm_approx_init_targets";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    IFPM_REQUIRE_NONNULL(fn, sources);
    if (sources->dim != a->dim)
      return IFPM_RAISE(IFPM_EBADLEN, "%s: sources have dim %zu, approximator %zu", fn, sources->dim, a->dim);
    if (m == 0) return IFPM_RAISE(IFPM_EINVAL, "%s: m is 0, at least one target is needed", fn);
    if (targets == nullptr && m > sources->n)
      return IFPM_RAISE(IFPM_EINVAL, "%s: targets is NULL and m = %zu exceeds the %zu sources", fn, m,
                        sources->n);
    if (targets != nullptr) {
      if (m > std::numeric_limits<size_t>::max() / a->dim)
        return IFPM_RAISE(IFPM_EINVAL, "%s: m = %zu targets overflow size_t", fn, m);
      if (int rc = ifpm::check_finite_points(fn, "targets", targets, m, a->dim)) return rc;
    }
    return init_plan(fn, *a, *sources, targets, m);
  });
}

namespace {

// The checks of every apply: an initialised plan, k * n finite values small enough that no
// output can overflow (outputs are bounded by max|f| (1 + 2 weight_bound)).
int check_apply(const char *fn, const ifpm_approx *a, size_t k, const double *f) {
  IFPM_REQUIRE_NONNULL(fn, a);
  IFPM_REQUIRE_NONNULL(fn, f);
  if (!a->initialised) return IFPM_RAISE(IFPM_ESTATE, "%s: apply before ifpm_approx_init", fn);
  const size_t most = std::numeric_limits<size_t>::max() / ifpm::plan_components(a->plan.dim, a->plan.taylor_order);
  const size_t rows = std::max(a->plan.n, a->plan.sources);
  if (k > most || rows > most / k)
    return IFPM_RAISE(IFPM_EINVAL, "%s: k = %zu fields of %zu particles overflow size_t", fn, k, rows);
  const size_t values = a->plan.sources * k;  // f is given at the sources
  double largest = 0;
  if (int rc = ifpm::check_finite_largest(fn, "f", f, values, &largest)) return rc;
  if (largest > std::numeric_limits<double>::max() / (4.0 * (1.0 + a->plan.weight_bound)))
    return IFPM_RAISE(IFPM_EDOM, "%s: max |f| = %g would overflow with this plan (weights sum to %g)",
                      fn, largest, a->plan.weight_bound);
  return IFPM_SUCCESS;
}

}  // namespace

IFPM_API int ifpm_approx_apply(const ifpm_approx *a, const double *f, double *value, double *grad) {
  static const char *fn = "ifpm_approx_apply";
  return guarded(fn, [&]() -> int {
    if (int rc = check_apply(fn, a, 1, f)) return rc;
    ifpm::apply_plan(*a, 1, f, value, grad);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_approx_apply_many(const ifpm_approx *a, size_t k, const double *f, double *value,
                                    double *grad) {
  static const char *fn = "ifpm_approx_apply_many";
  return guarded(fn, [&]() -> int {
    if (k == 0) return IFPM_RAISE(IFPM_EINVAL, "%s: k is 0, at least one field is needed", fn);
    if (int rc = check_apply(fn, a, k, f)) return rc;
    ifpm::apply_plan(*a, k, f, value, grad);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_approx_apply_hessian(const ifpm_approx *a, const double *f, double *hess) {
  static const char *fn = "ifpm_approx_apply_hessian";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    IFPM_REQUIRE_NONNULL(fn, f);
    IFPM_REQUIRE_NONNULL(fn, hess);
    if (!a->initialised) return IFPM_RAISE(IFPM_ESTATE, "%s: apply before ifpm_approx_init", fn);
    if (a->plan.taylor_order != 2)
      return IFPM_RAISE(IFPM_EINVAL, "%s: the plan is of order 1; set IFPM_PARAM_ORDER to 2 before init", fn);
    if (int rc = check_apply(fn, a, 1, f)) return rc;
    ifpm::apply_plan_hessian(*a, 1, f, hess);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_approx_apply_laplacian(const ifpm_approx *a, const double *f, double *lap) {
  static const char *fn = "ifpm_approx_apply_laplacian";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    IFPM_REQUIRE_NONNULL(fn, f);
    IFPM_REQUIRE_NONNULL(fn, lap);
    double largest = 0;
    if (a->initialised)  // f before the stencil: a bad field costs no build
      if (int rc = ifpm::check_finite_largest(fn, "f", f, a->plan.sources, &largest)) return rc;
    const ifpm::LaplacianStencil *stencil = nullptr;
    if (int rc = laplacian_of(fn, a, stencil)) return rc;
    if (stencil == nullptr) {  // HESSIAN_TRACE: the trace of the order-2 plan's Hessian, at any row
      if (int rc = check_apply(fn, a, 1, f)) return rc;
      ifpm::apply_plan_hessian_trace(*a, 1, f, lap);
      return IFPM_SUCCESS;
    }
    if (!std::isfinite(stencil->weight_bound) ||
        largest > std::numeric_limits<double>::max() / (2.0 * (1.0 + stencil->weight_bound)))
      return IFPM_RAISE(IFPM_EDOM, "%s: max |f| = %g would overflow with this Laplacian (weights sum to %g)", fn,
                        largest, stencil->weight_bound / 2);
    stencil->pairs.apply(f, lap, ifpm::thread_count(a->settings, stencil->pairs.rows() / 1024));
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_approx_laplacian_diagnostics(const ifpm_approx *a, double *diagonal, unsigned *flags) {
  static const char *fn = "ifpm_approx_laplacian_diagnostics";
  return guarded(fn, [&]() -> int {
    const ifpm::LaplacianStencil *stencil = nullptr;
    if (int rc = laplacian_of(fn, a, stencil)) return rc;
    if (stencil == nullptr) {  // HESSIAN_TRACE: the diagonal from the plan's trace weights
      hessian_trace_diagonal(*a, diagonal, flags);
      return IFPM_SUCCESS;
    }
    const ifpm::PairLaplacian &pairs = stencil->pairs;
    for (size_t i = 0; i < pairs.rows(); ++i) {
      if (diagonal) {
        double sum = 0;
        for (size_t e = pairs.offsets[i]; e < pairs.offsets[i + 1]; ++e) sum += pairs.weights[e];
        diagonal[i] = sum;
      }
      if (flags) flags[i] = pairs.consistent.empty() || pairs.consistent[i] ? 0u : unsigned{IFPM_FLAG_LAPLACIAN_INCONSISTENT};
    }
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_approx_diagnostics(const ifpm_approx *a, double *cond, unsigned *flags) {
  static const char *fn = "ifpm_approx_diagnostics";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, a);
    if (!a->initialised) return IFPM_RAISE(IFPM_ESTATE, "%s: diagnostics before ifpm_approx_init", fn);
    for (const ifpm::StencilBlock &block : a->plan.blocks)
      for (size_t k = 0; k < block.count; ++k) {
        const size_t i = a->plan.targets_order()[block.first_slot + k];
        if (cond) cond[i] = block.cond[k];
        if (flags) flags[i] = block.flags[k];
      }
    return IFPM_SUCCESS;
  });
}

IFPM_API size_t ifpm_approx_count_flagged(const ifpm_approx *a) {
  return a && a->initialised ? a->plan.flagged : 0;
}

IFPM_API size_t ifpm_approx_size(const ifpm_approx *a) { return a && a->initialised ? a->plan.n : 0; }

IFPM_API size_t ifpm_approx_sources(const ifpm_approx *a) { return a && a->initialised ? a->plan.sources : 0; }

IFPM_API size_t ifpm_approx_stencil_entries(const ifpm_approx *a) {
  return a && a->initialised ? a->plan.entries : 0;
}

}  // extern "C"
