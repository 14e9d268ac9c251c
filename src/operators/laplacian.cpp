// Which Laplacian an approximator applies, and its stencil, built on first use
// (laplacian.hpp says why lazily).
#include "operators/laplacian.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "approx/method.hpp"
#include "approx/supports.hpp"

namespace ifpm {

LaplacianSources laplacian_sources(const Approximator &a, const ifpm_particles &p, const double *targets,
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

int laplacian_kind(const Approximator &a) {
  if (a.settings.laplacian != IFPM_LAPLACIAN_AUTO) return a.settings.laplacian;
  if (a.settings.order == 2) return IFPM_LAPLACIAN_HESSIAN_TRACE;  // sph has no order 2
  return a.type == ifpm_approx_sph ? IFPM_LAPLACIAN_BROOKSHAW : IFPM_LAPLACIAN_POSITIVE;
}

namespace {

LaplacianStencil build_stencil(const Approximator &a, const LaplacianSources &sources) {
  const LaplacianPoints points = sources.points();
  // Rows are independent: the thread count changes the time, never the weights.
  const int threads = thread_count(a.settings, std::numeric_limits<std::size_t>::max());
  LaplacianStencil stencil;
  switch (sources.kind) {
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

const LaplacianStencil &laplacian_stencil(const Approximator &a, const LaplacianCache &cache) {
  return cache.get([&a, &cache] { return build_stencil(a, cache.sources()); });
}

}  // namespace ifpm
