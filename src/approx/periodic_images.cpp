#include "approx/periodic_images.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "approx/ifpm_reach.hpp"
#include "approx/support_repair.hpp"
#include "core/error.hpp"

namespace ifpm {
namespace {

// The candidates IFPM reads around a row before a repair walks further (ifpm_reach.hpp). A walk
// takes the nearest independent set, so a stencil within the reach was chosen among complete
// candidates: plan_within_reach checks the stencils.
std::size_t ifpm_candidates(std::size_t dim, int order) { return candidate_count(ifpm_unknowns(dim, order)); }

// Distance from x to the nearest face of the box on its periodic axes.
double distance_to_faces(const PeriodicBox &box, const double *x, std::size_t dim) {
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t d = 0; d < dim; ++d)
    if (box.periodic(d)) nearest = std::min(nearest, std::min(x[d] - box.lo[d], box.hi[d] - x[d]));
  return nearest;
}

// The largest distance to the k-th nearest particle of `images` (itself excluded at a particle)
// over the rows within `within` of a periodic face: the particles (targets null) or the targets.
double kth_distance_near_faces(const PeriodicImages &images, const PeriodicBox &box, std::size_t n,
                               const double *targets, std::size_t m, std::size_t k, double within) {
  const ifpm_particles &q = images.particles;
  k = std::min(k, q.n - 1);
  if (k == 0) return 0;
  const std::unique_ptr<NeighbourSearch> search = make_neighbour_search(q.positions.data(), q.n, q.dim);
  IndexList found;
  std::vector<double> dist2;
  double largest = 0;
  const std::size_t rows = targets ? m : n;
  for (std::size_t i = 0; i < rows; ++i) {
    const double *x = targets ? &targets[i * q.dim] : &q.positions[i * q.dim];
    if (!(distance_to_faces(box, x, q.dim) < within)) continue;
    if (targets)
      search->nearest(x, k, SIZE_MAX, found, dist2);
    else
      search->nearest_of(static_cast<index_t>(i), k, found, dist2);
    if (!dist2.empty()) largest = std::max(largest, std::sqrt(dist2.back()));
  }
  return largest;
}

// A kernel method's widest support at its rows, before any widening: the kernel's, or from the
// particles' own lengths, or from automatic supports' k-th distances (on images of `images`).
double base_support(const Approximator &a, const ifpm_particles &p, const PeriodicImages &images,
                    const double *targets, std::size_t m) {
  const double support_q = a.kernel->type->support_q;
  if (a.settings.support_neighbours > 0) {
    const double kth = kth_distance_near_faces(images, p.box, p.n, targets, m, a.settings.support_neighbours,
                                               std::numeric_limits<double>::infinity());
    return std::max(a.settings.support_factor * kth, a.kernel->support);
  }
  if (!p.smoothing_lengths.empty())
    return support_q * *std::max_element(p.smoothing_lengths.begin(), p.smoothing_lengths.end());
  return a.kernel->support;
}

}  // namespace

double smallest_period(const PeriodicBox &box, std::size_t dim) {
  double smallest = std::numeric_limits<double>::infinity();
  for (std::size_t d = 0; d < dim; ++d)
    if (box.periodic(d)) smallest = std::min(smallest, box.period(d));
  return smallest;
}

int check_reach(const PeriodicBox &box, std::size_t dim, double reach, const char *fn) {
  for (std::size_t d = 0; d < dim; ++d)
    if (box.periodic(d) && !(reach < 0.5 * box.period(d)))
      return IFPM_RAISE(IFPM_EINVAL,
                        "%s: the rows reach %g, half the period of axis %zu (%g) or more: a particle would meet its "
                        "own image (a smaller h or more particles per period)",
                        fn, reach, d, box.period(d));
  return IFPM_SUCCESS;
}

PeriodicImages periodic_images(const ifpm_particles &p, double reach, bool ranks) {
  const std::size_t dim = p.dim, n = p.n;
  const PeriodicBox &box = p.box;
  // Per particle, the periods each axis may shift it by (-1 near hi, +1 near lo, 0 always), and
  // their combinations but the particle itself: most particles, far from the faces, have none.
  auto shifts_of = [&](std::size_t i, int (*out)[3], std::size_t *counts) {
    const double *x = &p.positions[i * dim];
    bool any = false;
    for (std::size_t d = 0; d < dim; ++d) {
      counts[d] = 0;
      out[d][counts[d]++] = 0;
      if (!box.periodic(d)) continue;
      if (x[d] + box.period(d) < box.hi[d] + reach) out[d][counts[d]++] = 1, any = true;
      if (x[d] - box.period(d) >= box.lo[d] - reach) out[d][counts[d]++] = -1, any = true;
    }
    return any;
  };
  std::size_t total = n;
  int shifts[3][3];
  std::size_t counts[3];
  for (std::size_t i = 0; i < n; ++i)
    if (shifts_of(i, shifts, counts)) {
      std::size_t combinations = 1;
      for (std::size_t d = 0; d < dim; ++d) combinations *= counts[d];
      total += combinations - 1;
    }
  PeriodicImages images{ifpm_particles{dim, total, ParticleValues(total * dim), ParticleValues(total),
                                       ParticleValues(p.smoothing_lengths.empty() ? 0 : total), PeriodicBox{}},
                        std::vector<index_t>(total), {}, reach};
  ifpm_particles &q = images.particles;
  std::copy(p.positions.begin(), p.positions.end(), q.positions.begin());
  std::copy(p.volumes.begin(), p.volumes.end(), q.volumes.begin());
  std::copy(p.smoothing_lengths.begin(), p.smoothing_lengths.end(), q.smoothing_lengths.begin());
  std::iota(images.original.begin(), images.original.begin() + static_cast<std::ptrdiff_t>(n), index_t{0});
  std::size_t next = n;
  for (std::size_t i = 0; i < n; ++i) {
    if (!shifts_of(i, shifts, counts)) continue;
    std::size_t combinations = 1;
    for (std::size_t d = 0; d < dim; ++d) combinations *= counts[d];
    for (std::size_t c = 1; c < combinations; ++c, ++next) {  // c = 0: every shift 0, the particle
      for (std::size_t d = 0, rest = c; d < dim; rest /= counts[d], ++d)
        q.positions[next * dim + d] = p.positions[i * dim + d] + shifts[d][rest % counts[d]] * box.period(d);
      q.volumes[next] = p.volumes[i];
      if (!p.smoothing_lengths.empty()) q.smoothing_lengths[next] = p.smoothing_lengths[i];
      images.original[next] = static_cast<index_t>(i);
    }
  }
  if (!ranks) return images;
  // Ranks by position, the last axis first, ties (none between distinct points) by index.
  std::vector<index_t> by_position(total);
  std::iota(by_position.begin(), by_position.end(), index_t{0});
  std::sort(by_position.begin(), by_position.end(), [&](index_t a, index_t b) {
    for (std::size_t d = dim; d-- > 0;) {
      const double xa = q.positions[a * dim + d], xb = q.positions[b * dim + d];
      if (xa != xb) return xa < xb;
    }
    return a < b;
  });
  images.tie_rank.resize(total);
  for (std::size_t r = 0; r < total; ++r) images.tie_rank[by_position[r]] = static_cast<index_t>(r);
  return images;
}

int images_for_plan(const Approximator &a, const ifpm_particles &p, const double *targets, std::size_t m,
                    const char *fn, PeriodicImages &images) {
  const double half = 0.5 * smallest_period(p.box, p.dim);
  // A first reach from the mean spacing, grown until it covers what the rows read.
  double volume = 1;
  for (std::size_t d = 0; d < p.dim; ++d)
    if (p.box.periodic(d)) volume *= p.box.period(d);
  const double spacing = std::pow(volume / static_cast<double>(p.n), 1.0 / static_cast<double>(p.dim));
  double reach = std::min(4 * spacing, 0.5 * half);
  const double widest = std::nextafter(half, 0.0);
  const bool ranks = plan_needs_tie_ranks(a, p, targets);
  for (;;) {
    images = periodic_images(p, reach, ranks);
    // What the rows read, measured on these images: where they are too narrow, an overestimate.
    double needed = 0;
    if (a.type->needs_kernel) {
      needed = base_support(a, p, images, targets, m);
      // The support repair widens up to 5.96 times, here no further than the images reach.
      if (a.type == ifpm_approx_fpm && a.settings.support_repair && needed < half)
        needed = std::min(needed * widest_support_factor(), widest);
    } else {
      needed = kth_distance_near_faces(images, p.box, p.n, targets, m, ifpm_candidates(p.dim, a.settings.order),
                                       reach);
    }
    if (needed <= reach) return IFPM_SUCCESS;
    if (reach >= widest) return check_reach(p.box, p.dim, needed, fn);
    reach = std::min(std::max(needed, 1.25 * reach), widest);
  }
}

bool plan_within_reach(const Approximator &a, const PeriodicImages &images, const double *targets) {
  const Plan &plan = a.plan;
  const ifpm_particles &q = images.particles;
  const index_t *rows = plan.targets_order();
  const double reach2 = images.reach * images.reach;
  // The rows whose reach images_for_plan did not bound: IFPM's repaired ones (a walk), and a
  // kernel method's target whose support held no source (its value is the nearest source's).
  const unsigned unbounded = a.type->needs_kernel ? IFPM_FLAG_ISOLATED : IFPM_FLAG_STENCIL_REPAIRED;
  auto within = [&](const double *x, index_t slot) {
    const double *xj = &q.positions[plan.order[slot] * q.dim];
    double r2 = 0;
    for (std::size_t d = 0; d < q.dim; ++d) r2 += (xj[d] - x[d]) * (xj[d] - x[d]);
    return r2 < reach2;
  };
  for (const StencilBlock &block : plan.blocks)
    for (std::size_t k = 0; k < block.count; ++k) {
      if (!(block.flags[k] & unbounded)) continue;
      const index_t row = rows[block.first_slot + k];
      const double *x = targets ? &targets[row * q.dim] : &q.positions[row * q.dim];
      if (!block.reference.empty() && !within(x, block.reference[k])) return false;
      for (std::size_t e = block.offsets[k]; e < block.offsets[k + 1]; ++e)
        if (!within(x, block.neighbours[e])) return false;
    }
  return true;
}

bool plan_needs_tie_ranks(const Approximator &a, const ifpm_particles &p, const double *targets) {
  return !a.type->needs_kernel || targets != nullptr || a.settings.support_neighbours > 0 ||
         !p.smoothing_lengths.empty();
}

void fold_images(Plan &plan, const PeriodicImages &images, std::size_t n) {
  for (index_t &source : plan.order) source = images.original[source];
  plan.sources = n;
}

}  // namespace ifpm
