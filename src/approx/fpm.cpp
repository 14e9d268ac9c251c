// FPM (Liu, Xie & Liu 2005; the paper's eq. (4)/(5)): a first-order Taylor expansion at x_i,
// tested against the basis phi_1 = W and phi_{1+d} = dW/dx_d over the support (i included):
//   A c = sum_j phi(x_j) f_j V_j,  A_kl = sum_j phi_k(x_j) P_l(x_j - x_i) V_j,  P = [1, x - x_i].
// The system is formed scale-free: offsets divided by h and the derivative rows multiplied by
// h, so c = [f_i, h grad f_i] and A is O(1) whatever the units of x.
// Solved by LU when cond_1(A) <= COND_MAX; otherwise by a truncated-SVD pseudo-inverse
// (ILL_CONDITIONED, and REDUCED_ORDER when a direction of the gradient was dropped). A particle
// alone in its support keeps f_i with gradient 0 (ISOLATED | REDUCED_ORDER).
// The weights reproduce constants, so the plan stores them for f_j - f_i (see method.hpp).
// At a target y that is no particle the same system is formed at y over the sources within the
// support of y, and the weights are stored for f_j - f_ref, ref the nearest of those sources.
//
// Order 2 (IFPM_PARAM_ORDER = 2): the Taylor expansion to second order,
//   P = [1, o, o_a o_b (a < b), o_a^2 / 2],  o = (x - x_i)/h,  c = [f_i, h grad f_i, h^2 H_ab (a <= b)],
// tested against phi = [W, h dW/dx_d, h^2 d2W/dx_a dx_b (a <= b)]: (dim+1)(dim+2)/2 unknowns
// (3, 6, 10), the same LU, condition estimate, fallback and flags. The unknowns are the Hessian's
// entries themselves: the 1/2 of a diagonal Taylor term sits in P, not in c.
// This file: FPM's block builder (the support repair's loop, the rows written) and its type
// object; the moment system is fpm_system.hpp's (fpm_lanes.hpp in AVX2), the support widening
// fpm_widening.hpp's.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx/fpm_system.hpp"
#include "approx/fpm_widening.hpp"
#include "approx/method.hpp"
#include "approx/row_resolution.hpp"
#include "approx/support_repair.hpp"
#include "core/simd.hpp"
#include "kernels/shapes.hpp"
#include "linalg/local_solver.hpp"

namespace {

using ifpm::Support;
using ifpm::form_system;
using ifpm::order2_repair_factor;
using ifpm::widened_kernel;
using ifpm::write_weights;

// The entry of the stencil nearest to y (the lowest slot among equals).
ifpm::index_t nearest_of(const ifpm_particles &p, const double *y, const ifpm::IndexList &stencil) {
  ifpm::index_t best = stencil[0];
  double best_dist2 = std::numeric_limits<double>::infinity();
  for (ifpm::index_t j : stencil) {
    double dist2 = 0;
    for (std::size_t d = 0; d < p.dim; ++d) {
      const double r = p.positions[j * p.dim + d] - y[d];
      dist2 += r * r;
    }
    if (dist2 < best_dist2 || (dist2 == best_dist2 && j < best)) best = j, best_dist2 = dist2;
  }
  return best;
}

// Targets whose first supports are formed before any is inverted, so that their systems are
// inverted together (LocalSolver::invert_several).
constexpr std::size_t targets_together = 4;

// FPM's rows of one block: for each group of targets_together targets, their first supports
// formed and inverted together, then target by target the support repair and the weights.
template <std::size_t DIM, std::size_t ORDER, class Shape>
class FpmBlockBuilder {
 public:
  static constexpr std::size_t m = ifpm::plan_components(DIM, ORDER);

  FpmBlockBuilder(const ifpm::BuildInput &input, const Shape &shape_of, ifpm::StencilBlock &block)
      : input_(input),
        p_(input.particles),
        shape_of_(shape_of),
        block_(block),
        repair_(input.settings.support_repair),
        repair_cond_(std::min(input.settings.stencil_cond * (ORDER == 2 ? order2_repair_factor : 1.0),
                              input.settings.cond_max)),
        avx2_(ifpm::use_avx2()),  // decided once per process; asked once per block
        limits_(input.settings.cond_max),
        solver_(m, m, DIM) {}

  void build() {
    block_.start(m, 20);
    const std::size_t end = block_.first_slot + block_.count;
    for (std::size_t group = block_.first_slot; group < end; group += targets_together) {
      const std::size_t members = std::min(targets_together, end - group);
      form_first_supports(group, members);
      for (std::size_t g = 0; g < members; ++g) finish_row(group + g, supports_[g], own_kernels_[g]);
    }
  }

 private:
  // The target's own entry in its stencil: 1 for a particle, 0 for a point that is no particle.
  static std::size_t own_entries(ifpm::index_t self) { return self == ifpm::no_source ? 0 : 1; }

  // A support's stencil and system, within radius `kernel.support` of xi (not inverted).
  void form(Support<m> &support, const ifpm_kernel &kernel, const double *xi, ifpm::index_t self) {
    input_.radius_search->within(xi, kernel.support, support.stencil);
    support.cond = std::numeric_limits<double>::infinity();
    support.formed = support.stencil.size() > own_entries(self);
    if (support.formed)
      support.neighbour_weight = form_system<DIM, ORDER>(p_, kernel, shape_of_, avx2_, xi, self, support.stencil,
                                                         support.basis, support.taylor, support.moment);
  }
  // One support tried again (the first is form_first_supports'): its stencil, system and inverse.
  void attempt(Support<m> &support, const ifpm_kernel &kernel, const double *xi, ifpm::index_t self) {
    form(support, kernel, xi, self);
    if (support.formed) support.cond = solver_.invert(support.moment, support.inverse);
  }
  // Whether the repair may try the support `widening` times wider: at most max_support_widenings,
  // and on a periodic set no wider than the images reach (Settings::widest_support).
  bool may_widen(const ifpm_kernel &own_kernel, int widening) const {
    return widening <= ifpm::max_support_widenings &&
           (input_.settings.widest_support == std::numeric_limits<double>::infinity() ||
            widened_kernel(own_kernel, widening).support < input_.settings.widest_support);
  }
  // Whether a tried support is too sparse.
  static bool sparse(const Support<m> &support) { return ifpm::sparse_support(support); }

  // The first support of each of the group's targets, their systems inverted together.
  void form_first_supports(std::size_t group, std::size_t members) {
    const double *moments[targets_together];
    double *inverses[targets_together], conds[targets_together];
    std::size_t systems = 0, member_of[targets_together];
    for (std::size_t g = 0; g < members; ++g) {
      own_kernels_[g] = input_.kernel_of(group + g);  // the target's own h: made once
      form(supports_[g], own_kernels_[g], input_.target(group + g), input_.self_of(group + g));
      if (!supports_[g].formed) continue;
      moments[systems] = supports_[g].moment;
      inverses[systems] = supports_[g].inverse;
      member_of[systems++] = g;
    }
    solver_.invert_several(systems, moments, inverses, conds);
    for (std::size_t k = 0; k < systems; ++k) supports_[member_of[k]].cond = conds[k];
  }

  // The support repair on target t's first support: a support that is too sparse or too
  // ill-conditioned is retried 1.25x wider, up to 8 times; the first that passes is kept, else
  // the best tried (a support that is not sparse before one that is, then the lowest cond).
  // Best, not widest: a boundary particle is one-sided whatever its support, and widening it
  // only adds O(h) error. Leaves the kept support in `support`; returns its widening.
  int repair_support(std::size_t t, Support<m> &support, const ifpm_kernel &own_kernel) {
    const double *xi = input_.target(t);
    const ifpm::index_t self = input_.self_of(t);
    int widening = 0, best = 0;
    bool best_sparse = true, passed = false;
    double best_cond = std::numeric_limits<double>::infinity();
    for (;; ++widening) {
      if (widening > 0) attempt(support, widened_kernel(own_kernel, widening), xi, self);
      const bool too_sparse = sparse(support);
      passed = !too_sparse && support.cond <= repair_cond_;
      if (!repair_ || passed) break;
      if (widening == 0 || (best_sparse && !too_sparse) || (best_sparse == too_sparse && support.cond < best_cond))
        best = widening, best_sparse = too_sparse, best_cond = support.cond;
      if (!may_widen(own_kernel, widening + 1)) break;
    }
    if (repair_ && !passed && widening != best) {  // none passed, and the best was an earlier one
      widening = best;
      attempt(support, widened_kernel(own_kernel, widening), xi, self);
    }
    return widening;
  }

  // Target t's row: the repaired support, its solve and its weights. A row whose gradient is not
  // resolved (row_resolution.hpp) is treated as a degenerate system: retried on wider supports
  // (with the support repair), else the truncated solve (ILL_CONDITIONED | REDUCED_ORDER).
  void finish_row(std::size_t t, Support<m> &support, const ifpm_kernel &own_kernel) {
    const double *xi = input_.target(t);
    const ifpm::index_t self = input_.self_of(t);
    int widening = repair_support(t, support, own_kernel);
    unsigned flags = widening > 0 ? IFPM_FLAG_SUPPORT_WIDENED : IFPM_FLAG_OK;
    if (support.stencil.size() <= own_entries(self)) {  // empty stencil: value f_i, gradient 0
      ifpm::index_t reference = self;
      if (self == ifpm::no_source) {  // a point that is no particle: the nearest source's value
        input_.nearest_search->nearest(xi, 1, SIZE_MAX, support.stencil, nearest_dist2_);
        reference = support.stencil[0];
      }
      ifpm::finish_target(input_, block_, std::numeric_limits<double>::infinity(),
                          flags | IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER, reference);
      return;
    }
    double cond = support.cond;
    ifpm::index_t reference = ifpm::no_source;
    bool written = false;  // a row of full order
    if (cond <= input_.settings.cond_max) {
      reference = write_row(xi, self, support, own_kernel, widening);
      written = resolved_;
      for (int wider = widening + 1; !written && repair_ && may_widen(own_kernel, wider); ++wider) {
        block_.discard_row();
        attempt(support, widened_kernel(own_kernel, wider), xi, self);
        if (sparse(support) || !(support.cond <= repair_cond_)) continue;
        reference = write_row(xi, self, support, own_kernel, wider);
        if (resolved_) written = true, cond = support.cond, flags = IFPM_FLAG_SUPPORT_WIDENED;
      }
      if (!written) {
        block_.discard_row();
        attempt(support, widened_kernel(own_kernel, widening), xi, self);  // the kept support, again
      }
    }
    if (!written) {  // ill-conditioned or unresolved: the truncated solve
      flags |= IFPM_FLAG_ILL_CONDITIONED;
      if (solver_.pseudo_inverse(support.moment, m, input_.settings.fallback_cond(), support.inverse) < m)
        flags |= IFPM_FLAG_REDUCED_ORDER;
      reference = write_row(xi, self, support, own_kernel, widening);
      if (!resolved_) flags |= IFPM_FLAG_REDUCED_ORDER;
    }
    ifpm::finish_target(input_, block_, cond, flags, reference);
  }

  // The weights of the support's solution (support.inverse) as a row of the block, for f_j - f_ref:
  // c = A^-1 phi(x_j), the gradient rows carrying the factor h back out. The reference is the
  // particle itself, or at a point that is no particle the nearest source of the stencil; it
  // contributes f_ref - f_ref = 0 and is left out of the stencil (which loses it). Sets
  // resolved_; returns the reference.
  [[gnu::always_inline]] ifpm::index_t write_row(const double *xi, ifpm::index_t self, Support<m> &support,
                                                 const ifpm_kernel &own_kernel,
                          int widening) {
    ifpm::IndexList &stencil = support.stencil;
    const ifpm_kernel kernel = widening == 0 ? own_kernel : widened_kernel(own_kernel, widening);
    const ifpm::index_t reference = self != ifpm::no_source ? self : nearest_of(p_, xi, stencil);
    const auto reference_entry = std::find(stencil.begin(), stencil.end(), reference);
    const std::size_t reference_slot = static_cast<std::size_t>(reference_entry - stencil.begin());
    const std::size_t slots = stencil.size();  // the basis's entries, the reference's included
    if (reference_entry != stencil.end()) stencil.erase(reference_entry);
    double *w = block_.append(stencil.data(), stencil.size());
    const ifpm::RowSums sums = write_weights<DIM, ORDER, Shape>(avx2_, support.inverse, support.basis.data(), slots,
                                                                reference_slot, kernel.inverse_h, w);
    block_.set_row_bound(sums.bound);
    resolved_ = limits_.resolved(sums.gradient, kernel.support, xi, DIM);
    return reference;
  }

  const ifpm::BuildInput &input_;
  const ifpm_particles &p_;
  const Shape &shape_of_;
  ifpm::StencilBlock &block_;
  const bool repair_;
  const double repair_cond_;
  const bool avx2_;
  const ifpm::GradientLimits limits_;
  bool resolved_ = false;  // write_row's verdict on the row it wrote
  ifpm::LocalSolver solver_;
  Support<m> supports_[targets_together];
  ifpm_kernel own_kernels_[targets_together];  // each target's kernel of its own h
  std::vector<double> nearest_dist2_;
};

template <std::size_t DIM, std::size_t ORDER, class Shape>
void fpm_build(const ifpm::BuildInput &input, const Shape &shape_of, ifpm::StencilBlock &block) {
  FpmBlockBuilder<DIM, ORDER, Shape>(input, shape_of, block).build();
}

void fpm_build_block(const ifpm::BuildInput &input, ifpm::StencilBlock &block) {
  const bool second = input.settings.order == 2;
  ifpm::with_shape(input.kernel->type, [&](const auto &shape) {  // the kernel's shape inlined
    switch (input.particles.dim) {
      case 1: second ? fpm_build<1, 2>(input, shape, block) : fpm_build<1, 1>(input, shape, block); break;
      case 2: second ? fpm_build<2, 2>(input, shape, block) : fpm_build<2, 1>(input, shape, block); break;
      default: second ? fpm_build<3, 2>(input, shape, block) : fpm_build<3, 1>(input, shape, block); break;
    }
  });
}

const ifpm_approx_type fpm_type = {"fpm", true, true, fpm_build_block};

}  // namespace

extern "C" {
IFPM_API const ifpm_approx_type *ifpm_approx_fpm = &fpm_type;
}
