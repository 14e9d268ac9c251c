// IFPM, the paper's eq. (11)/(12): value and gradient (order 2: and Hessian) of the Taylor fit
// through the nearest other particles, C c = F, no kernel and no volumes. This file builds a
// block of rows: the nearest set, and where it is singular, ill-conditioned or extrapolates,
// the search and repairs of ifpm_order_one.cpp, ifpm_order_two.cpp and ifpm_repairs.cpp.
// Why the nearest set is not always kept (the paper's "C is always invertible" is false, and
// on graded or random sets it extrapolates), the repairs, the thresholds and what they were
// measured to gain: doc/methods.md, IFPM and Second order.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx/ifpm_reach.hpp"
#include "approx/ifpm_stencils.hpp"
#include "approx/method.hpp"
#include "approx/row_resolution.hpp"

namespace {

using ifpm::index_t;
using ifpm::IfpmScratch;
using ifpm::RowCheck;
using ifpm::append_resolved;
using ifpm::append_weights;
using ifpm::choose_lower_truncation;
using ifpm::fill_system;
using ifpm::nearest_distance;
using ifpm::order_two_least_squares;
using ifpm::order_two_nearest;
using ifpm::truncation_length;

// How far the search and the repairs read (ifpm_reach.hpp, which libifpm_mpi's halos read too).
using ifpm::candidate_count;
constexpr bool reach_counts_plan_components() {
  for (std::size_t dim = 1; dim <= 3; ++dim)
    for (int order = 1; order <= 2; ++order)
      if (ifpm::ifpm_unknowns(dim, order) != ifpm::plan_components(dim, static_cast<std::size_t>(order)))
        return false;
  return true;
}
static_assert(reach_counts_plan_components(), "ifpm_reach.hpp's unknowns are the plan's components");

// Order 1 looks for a stencil that extrapolates less than the nearest dim+1 when the nearest
// set's truncation length (truncation_length()) exceeds this many times the distance to the
// nearest particle: just above a uniform grid's interior nearest set (0 in 1D, 1/sqrt 2 in 2D,
// 1 in 3D), so that grids keep the paper's stencil bit for bit.
// 1D keeps the two nearest (the paper's Tables 1-2 and 4, which tests pin stencil by stencil).
constexpr double search_above[3] = {std::numeric_limits<double>::infinity(), 0.75, 1.05};

void ifpm_build_block(const ifpm::BuildInput &input, ifpm::StencilBlock &block) {
  const ifpm_particles &p = input.particles;
  const std::size_t dim = p.dim;
  const std::size_t m = ifpm::plan_components(dim, static_cast<std::size_t>(input.settings.order));
  const bool second_order = m > dim + 1;
  const double cond_max = input.settings.cond_max;
  const double repair_above = std::min(input.settings.stencil_cond, cond_max);
  const ifpm::GradientLimits limits(cond_max);
  block.start(m, m);
  IfpmScratch scratch(m, dim);

  bool wanted_candidates = second_order;  // by the target before (see nearest below)
  for (std::size_t t = block.first_slot; t < block.first_slot + block.count; ++t) {
    const double *xi = input.target(t);
    const index_t self = input.self_of(t);

    // The k nearest sources other than the target's own particle (and their squared distances
    // in scratch.dist2). The order (distance, then tie rank) is total, so a smaller query's
    // answer is the prefix of a larger one's: the target's queries are answered from its largest
    // so far, and its first asks for the candidate_count(m) nearest straight away when the
    // previous target (its neighbour in the spatial order) wanted them, as order 2 always does
    // and order 1 does where the nearest set extrapolates (most particles of a random set, few
    // of a grid's). One query then serves the m nearest and the candidates, where the kd-tree's
    // queries weighed on IFPM's init. The answers are the same either way.
    scratch.queried_k = 0;
    const bool candidates_first = wanted_candidates;  // ask for the candidates in the first query
    wanted_candidates = false;
    auto nearest = [&](std::size_t k, std::vector<index_t> &out) {
      wanted_candidates = wanted_candidates || k >= candidate_count(m);
      if (k > scratch.queried_k && !(scratch.queried.size() < scratch.queried_k)) {
        scratch.queried_k = std::max(k, candidates_first ? candidate_count(m) : k);
        if (self != ifpm::no_source)
          input.nearest_search->nearest_of(self, scratch.queried_k, scratch.queried, scratch.queried_dist2);
        else
          input.nearest_search->nearest(xi, scratch.queried_k, SIZE_MAX, scratch.queried, scratch.queried_dist2);
      }
      const auto found = static_cast<std::ptrdiff_t>(std::min(k, scratch.queried.size()));
      out.assign(scratch.queried.begin(), scratch.queried.begin() + found);
      scratch.dist2.assign(scratch.queried_dist2.begin(), scratch.queried_dist2.begin() + found);
    };
    nearest(m, scratch.nearest);
    if (scratch.nearest.empty()) {  // a set of one particle: value f_i, gradient 0
      ifpm::finish_target(input, block, std::numeric_limits<double>::infinity(),
                          IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER, self);
      continue;
    }
    // Weights are for f_j - f_ref: the particle itself, or at a point that is no particle its
    // nearest source (whose own term is then f_ref - f_ref = 0).
    const index_t reference = self != ifpm::no_source ? self : scratch.nearest[0];
    const RowCheck check{limits, xi};

    double cond = std::numeric_limits<double>::infinity();
    if (second_order) {
      nearest(candidate_count(m), scratch.nearest);
      std::size_t nearest_rows = 0;
      if (order_two_nearest(p, xi, repair_above, input.settings.fallback_cond(), check, scratch, block, cond,
                            nearest_rows)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
        continue;
      }
      if (order_two_least_squares(p, xi, repair_above, input.settings.fallback_cond(), nearest_rows, check,
                                  scratch, block)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
        continue;
      }
    } else if (scratch.nearest.size() == m) {
      const double scale = fill_system(p, xi, scratch.nearest, m, m, scratch.system.data());
      cond = scratch.solver.invert(scratch.system.data(), scratch.inverse.data());
      if (cond <= repair_above) {
        // The search is for a particle's own stencil; a target that is no particle keeps the
        // nearest fit, which passes through a source it coincides with.
        if (self != ifpm::no_source && input.settings.stencil_search) {
          const double length =
              truncation_length(p, xi, scratch.nearest.data(), m, scratch.inverse.data(), m, scale);
          const double extrapolating = search_above[dim - 1] * nearest_distance(p, xi, scratch.nearest);
          if (length > extrapolating) {
            nearest(candidate_count(m), scratch.nearest);
            if (choose_lower_truncation(p, xi, repair_above, input.settings.fallback_cond(), length,
                                        extrapolating, check, scratch, block)) {
              ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
              continue;
            }
            nearest(m, scratch.nearest);
          }
        }
        if (append_resolved(block, scratch.nearest, scratch.inverse.data(), m, m, dim, scale, check)) {
          ifpm::finish_target(input, block, cond, IFPM_FLAG_OK, reference);
          continue;
        }
        // An unresolved nearest set (its points on a line or plane to the coordinates' rounding)
        // is repaired as a singular one.
      }
    }

    // Repair 1: a least-squares fit over the nearest candidates, when they span the space.
    nearest(candidate_count(m), scratch.nearest);
    const std::size_t rows = std::max(scratch.nearest.size(), m);
    const double scale = fill_system(p, xi, scratch.nearest, rows, m, scratch.system.data());
    const std::size_t rank =
        scratch.solver.pseudo_inverse(scratch.system.data(), rows, input.settings.fallback_cond(),
                                      scratch.inverse.data());
    if (rank == m && append_resolved(block, scratch.nearest, scratch.inverse.data(), rows, m, dim, scale, check)) {
      ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
      continue;
    }

    // Repair 2: the candidates lie on a lower-dimensional set (a line of particles, a column
    // of a grid spaced 1e-6 in y, a cluster): walk further along the nearest-neighbour list,
    // 4x wider each time (ifpm_reach.hpp), for the nearest affinely independent set.
    const bool independent = ifpm::walk_to_independent_set(
        p, xi, m, second_order, scratch,
        [&nearest](std::size_t k, std::vector<index_t> &out) { nearest(k, out); });
    if (independent) {
      const double chosen_scale = fill_system(p, xi, scratch.chosen, m, m, scratch.chosen_system.data());
      if (scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data()) <= cond_max &&
          append_resolved(block, scratch.chosen, scratch.chosen_inverse.data(), m, m, dim, chosen_scale, check)) {
        ifpm::finish_target(input, block, cond, IFPM_FLAG_STENCIL_REPAIRED, reference);
        continue;
      }
    }

    // Nothing spans the space: the truncated least-squares fit of repair 1 recovers what it
    // can (the gradient along a line of particles), flagged.
    unsigned flags = IFPM_FLAG_STENCIL_REPAIRED | IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER;
    // Rank 1: the candidates are one point as far as the fit can tell, and their mean would
    // be no value for x_i. Keep f_i with gradient 0 (an empty differenced stencil).
    if (rank > 1) append_weights(block, scratch.nearest, scratch.inverse.data(), rows, m, dim, scale);
    ifpm::finish_target(input, block, cond, flags, reference);
  }
}
const ifpm_approx_type ifpm_type = {"ifpm", false, true, ifpm_build_block};

}  // namespace

extern "C" {
IFPM_API const ifpm_approx_type *ifpm_approx_ifpm = &ifpm_type;
}
