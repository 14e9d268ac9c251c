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

PeriodicImages periodic_images(const ifpm_particles &p, double reach) {
  const std::size_t dim = p.dim, n = p.n;
  const PeriodicBox &box = p.box;
  // Per particle, each axis's shifts that bring an image within reach: -1, 0, +1 periods.
  std::vector<double> positions(p.positions.begin(), p.positions.end());
  std::vector<double> volumes(p.volumes.begin(), p.volumes.end());
  std::vector<double> lengths(p.smoothing_lengths.begin(), p.smoothing_lengths.end());
  std::vector<index_t> original(n);
  std::iota(original.begin(), original.end(), index_t{0});
  std::size_t combinations = 1;
  for (std::size_t d = 0; d < dim; ++d) combinations *= 3;
  for (std::size_t i = 0; i < n; ++i) {
    const double *x = &p.positions[i * dim];
    for (std::size_t c = 0; c < combinations; ++c) {  // c's base-3 digits: shifts -1, 0, +1 per axis
      if (c == combinations / 2) continue;             // all digits 1: no shift, the particle itself
      double shifted[3];
      bool inside = true;
      for (std::size_t d = 0, rest = c; d < dim; ++d, rest /= 3) {
        const int shift = static_cast<int>(rest % 3) - 1;
        shifted[d] = x[d];
        if (shift == 0) continue;
        if (!box.periodic(d)) {
          inside = false;
          break;
        }
        shifted[d] = x[d] + shift * box.period(d);
        inside = shift > 0 ? shifted[d] < box.hi[d] + reach : shifted[d] >= box.lo[d] - reach;
        if (!inside) break;
      }
      if (!inside) continue;
      positions.insert(positions.end(), shifted, shifted + dim);
      volumes.push_back(p.volumes[i]);
      if (!lengths.empty()) lengths.push_back(p.smoothing_lengths[i]);
      original.push_back(static_cast<index_t>(i));
    }
  }
  const std::size_t total = original.size();
  PeriodicImages images{ifpm_particles{dim, total, ParticleValues(positions.begin(), positions.end()),
                                       ParticleValues(volumes.begin(), volumes.end()),
                                       ParticleValues(lengths.begin(), lengths.end()), PeriodicBox{}},
                        std::move(original), std::vector<index_t>(total), reach};
  // Ranks by position, the last axis first, ties (none between distinct points) by index.
  std::vector<index_t> by_position(total);
  std::iota(by_position.begin(), by_position.end(), index_t{0});
  std::sort(by_position.begin(), by_position.end(), [&](index_t a, index_t b) {
    for (std::size_t d = dim; d-- > 0;) {
      const double xa = images.particles.positions[a * dim + d], xb = images.particles.positions[b * dim + d];
      if (xa != xb) return xa < xb;
    }
    return a < b;
  });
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
  for (;;) {
    images = periodic_images(p, reach);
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

bool plan_within_reach(const Plan &plan, const PeriodicImages &images, const double *targets) {
  const ifpm_particles &q = images.particles;
  const index_t *rows = plan.targets_order();
  const double reach2 = images.reach * images.reach;
  for (const StencilBlock &block : plan.blocks)
    for (std::size_t k = 0; k < block.count; ++k) {
      const index_t row = rows[block.first_slot + k];
      const double *x = targets ? &targets[row * q.dim] : &q.positions[row * q.dim];
      for (std::size_t e = block.offsets[k]; e < block.offsets[k + 1]; ++e) {
        const double *xj = &q.positions[plan.order[block.neighbours[e]] * q.dim];
        double r2 = 0;
        for (std::size_t d = 0; d < q.dim; ++d) r2 += (xj[d] - x[d]) * (xj[d] - x[d]);
        if (!(r2 < reach2)) return false;
      }
    }
  return true;
}

void fold_images(Plan &plan, const PeriodicImages &images, std::size_t n) {
  for (index_t &source : plan.order) source = images.original[source];
  plan.sources = n;
}

}  // namespace ifpm
