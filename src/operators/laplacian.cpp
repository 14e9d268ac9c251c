// Which Laplacian an approximator applies, and its stencil, built on first use
// (laplacian.hpp says why lazily).
#include "operators/laplacian.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "approx/method.hpp"
#include "approx/periodic_images.hpp"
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

LaplacianStencil build_on(const Approximator &a, const LaplacianSources &sources);

// Whether every pair of the stencil joins points less than `reach` apart.
bool pairs_within(const PairLaplacian &pairs, const LaplacianPoints &points, double reach) {
  for (std::size_t i = 0; i < pairs.rows(); ++i)
    for (std::size_t e = pairs.offsets[i]; e < pairs.offsets[i + 1]; ++e) {
      double r2 = 0;
      for (std::size_t d = 0; d < points.dim; ++d) {
        const double r = points.positions[pairs.neighbours[e] * points.dim + d] - points.positions[i * points.dim + d];
        r2 += r * r;
      }
      if (!(r2 < reach * reach)) return false;
    }
  return true;
}

// A periodic set's stencil: built on the images init kept, or on wider ones when a row read
// beyond them (the positive stencil's repairs look at more particles than the plan does), then
// its pairs folded onto the particles the images copy.
LaplacianStencil build_periodic(const Approximator &a, const LaplacianSources &sources) {
  LaplacianStencil stencil = build_on(a, sources);
  LaplacianSources wider;
  double reach = sources.reach;
  const LaplacianSources *built = &sources;
  while (!pairs_within(stencil.pairs, built->points(), reach)) {
    reach = std::min(2 * reach, std::nextafter(0.5 * smallest_period(sources.box, sources.dim), 0.0));
    ifpm_particles particles{sources.dim, sources.originals,
                             ParticleValues(sources.positions.begin(),
                                            sources.positions.begin() + static_cast<std::ptrdiff_t>(sources.originals * sources.dim)),
                             ParticleValues(sources.volumes.begin(),
                                            sources.volumes.begin() + static_cast<std::ptrdiff_t>(sources.originals)),
                             {}, sources.box};
    PeriodicImages images = periodic_images(particles, reach);
    wider.kind = sources.kind, wider.dim = sources.dim, wider.rows = sources.rows, wider.row_h = sources.row_h;
    wider.n = images.particles.n;
    wider.positions = std::move(images.particles.positions);
    wider.volumes = std::move(images.particles.volumes);
    wider.image_of = std::move(images.original);
    wider.tie_rank = std::move(images.tie_rank);
    stencil = build_on(a, wider);
    built = &wider;
    if (reach >= 0.5 * smallest_period(sources.box, sources.dim) * (1 - 1e-12)) break;  // as wide as they go
  }
  for (index_t &j : stencil.pairs.neighbours) j = built->image_of[j];
  return stencil;
}

LaplacianStencil build_stencil(const Approximator &a, const LaplacianSources &sources) {
  return sources.image_of.empty() ? build_on(a, sources) : build_periodic(a, sources);
}

LaplacianStencil build_on(const Approximator &a, const LaplacianSources &sources) {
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
        const auto search = make_neighbour_search(points.positions, points.n, points.dim,
                                                  sources.tie_rank.empty() ? nullptr : sources.tie_rank.data());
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
