// Which Laplacian an approximator applies, and its stencil, built on first use
// (laplacian.hpp says why lazily).
#include "operators/laplacian.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "approx/method.hpp"
#include "approx/supports.hpp"
#include "core/error.hpp"

namespace ifpm {

LaplacianSources laplacian_sources(const ifpm_approx &a, const ifpm_particles &p, const double *targets,
                                   std::size_t m) {
  LaplacianSources sources;
  sources.kind = laplacian_kind(a);
  sources.n = p.n, sources.rows = m, sources.dim = p.dim;
  sources.at_particles = targets == nullptr;
  // The Hessian's trace comes from the plan's own weights: nothing to keep.
  if (sources.kind == IFPM_LAPLACIAN_HESSIAN_TRACE) return sources;
  if (!sources.at_particles) return sources;  // no pair-form Laplacian at points that are no particles
  sources.positions = p.positions;
  sources.volumes = p.volumes;
  if (has_target_smoothing_lengths(a, p)) sources.row_h.resize(m);
  return sources;
}

void set_row_lengths(LaplacianSources &sources, const Plan &plan) {
  if (sources.row_h.empty()) return;
  const index_t *rows = plan.targets_order();
  for (std::size_t t = 0; t < plan.target_h.size(); ++t) sources.row_h[rows[t]] = plan.target_h[t];
}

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

int laplacian_kind(const ifpm_approx &a) {
  if (a.settings.laplacian != IFPM_LAPLACIAN_AUTO) return a.settings.laplacian;
  if (a.settings.order == 2) return IFPM_LAPLACIAN_HESSIAN_TRACE;  // sph has no order 2
  return a.type == ifpm_approx_sph ? IFPM_LAPLACIAN_BROOKSHAW : IFPM_LAPLACIAN_POSITIVE;
}

namespace {

LaplacianStencil build_stencil(const ifpm_approx &a) {
  const LaplacianPoints points = a.laplacian.sources().points();
  // Rows are independent: the thread count changes the time, never the weights.
  const int threads = thread_count(a.settings, std::numeric_limits<std::size_t>::max());
  LaplacianStencil stencil;
  switch (a.laplacian.sources().kind) {
    case IFPM_LAPLACIAN_BROOKSHAW: stencil.pairs = brookshaw_laplacian(points, *a.kernel); break;
    case IFPM_LAPLACIAN_POSITIVE:
      // Candidates as the method sees its neighbours: the kernel's (weighted as Brookshaw's
      // form weights them), or IFPM's nearest particles.
      if (a.type->needs_kernel) {
        stencil.pairs = positive_laplacian(points, brookshaw_laplacian(points, *a.kernel), nullptr, threads);
      } else {
        const auto search = make_neighbour_search(points.positions, points.n, points.dim);
        stencil.pairs =
            positive_laplacian(points, ifpm_candidates(points, search.get()), search.get(), threads);
      }
      break;
    default:  // IFPM_LAPLACIAN_HESSIAN_TRACE is applied from the plan (capi/approx.cpp), not built here
      break;
  }
  const PairLaplacian &pairs = stencil.pairs;
  for (std::size_t i = 0; i < pairs.rows(); ++i) {
    double diagonal = 0;
    for (std::size_t e = pairs.offsets[i]; e < pairs.offsets[i + 1]; ++e) diagonal += pairs.weights[e];
    stencil.weight_bound = std::max(stencil.weight_bound, 2 * diagonal);  // +Inf if a weight overflowed
  }
  return stencil;
}

}  // namespace

const LaplacianStencil &laplacian_stencil(const ifpm_approx &a) {
  return a.laplacian.get([&a] { return build_stencil(a); });
}

}  // namespace ifpm
