// The derivatives a scene takes, from the library's approximators (public API only):
//   gradient   - the scene method's first-order operator (one ifpm_approx_apply);
//   Laplacian  - as config.laplacian says:
//                positive  - ifpm_approx_apply_laplacian with IFPM_LAPLACIAN_POSITIVE: a
//                            positive, second-order stencil found among the kernel's neighbours
//                            (SPH, FPM) or the nearest particles (IFPM); the default for FPM and
//                            IFPM;
//                brookshaw - IFPM_LAPLACIAN_BROOKSHAW, SPH's
//                            lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,
//                            the default for SPH;
//                div_grad  - the first-order operator applied to u and then to each gradient
//                            component (one ifpm_approx_apply_many over the dim components), summing
//                            the diagonal derivatives (1 + dim gradients of a field).
// The pair-form Laplacians (positive, brookshaw) are built for the particles that evolve only:
// their approximator is planned on the particles ordered free first (a stable partition) with
// ifpm_approx_init_targets(sources, NULL, free), so the rows of particles a boundary condition
// sets cost nothing. Without such particles one approximator serves gradient and Laplacian.
// Only what is asked for is built: no gradient approximator without a gradient or div_grad,
// no Laplacian stencil without a pair-form Laplacian.
// Over several processes (Distribution) each plans only its block of an approximator's rows
// (the serial plan's rows, in their order, split in contiguous blocks) and the blocks'
// results are gathered. Its local plan is on every particle (all are replicated), ordered so
// that its rows come out equal to the serial plan's: kernel methods put the block first
// (their weights do not depend on the particles' order), IFPM keeps the serial order, whose
// ranks break its distance ties, and computes the rows before the block too, discarding them.
#ifndef IFPM_SCENE_OPERATORS_HPP
#define IFPM_SCENE_OPERATORS_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include <ifpm/ifpm_approx.h>

#include "config.hpp"
#include "distribution.hpp"
#include "layout.hpp"
#include "simulation.hpp"

namespace ifpm::scene {

struct ApproxFree {
  void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
};
using ApproxHandle = std::unique_ptr<ifpm_approx, ApproxFree>;

// This process's part of a serial plan on the particles `serial_order` whose rows are the first
// `serial_rows` of them: rows [first, last) of those, from a local plan on the particles `set`
// whose rows are its first `rows` slots, of which the first `skip` are other processes'.
struct RowBlock {
  ApproxHandle approx;  // null when the block is empty
  std::vector<std::size_t> set;
  std::size_t rows = 0, skip = 0, first = 0, last = 0, serial_rows = 0;
  bool in_layout_order = false;                // set[k] == k: fields need no reordering
  std::vector<double> set_values, row_values;  // scratch: a field in set order, the plan's rows
};

class Operators {
 public:
  // fixed[i]: particle i's value is set by a boundary condition (its Laplacian is not needed).
  // Planned here and agreed over distribution's processes: they all throw alike.
  Operators(const Config &config, const ParticleLayout &layout, const std::vector<bool> &fixed,
            bool need_gradient, bool need_laplacian, const Distribution &distribution);
  ~Operators();
  Operators(const Operators &) = delete;
  Operators &operator=(const Operators &) = delete;

  // grad: n*dim, point-major. Requires need_gradient or a first-order Laplacian.
  void gradient(const double *u, double *grad, OperatorCounts &counts);
  // lap: n (0 at fixed particles under a pair-form Laplacian). Requires need_laplacian.
  void laplacian(const double *u, double *lap, OperatorCounts &counts);
  // Whether the Laplacian has the pair form (positive, brookshaw); then over the particles that
  // evolve: max_i sum_j w_ij (explicit Euler keeps the maximum principle for D dt <= 1 / this),
  // and the rows without a stencil exact for quadratics (IFPM_FLAG_LAPLACIAN_INCONSISTENT).
  bool pair_laplacian() const { return pair_laplacian_; }
  double largest_laplacian_diagonal() const { return largest_diagonal_; }
  std::size_t laplacian_inconsistent() const { return inconsistent_; }
  // What the constructor built: gradient approximators and pair-form Laplacians (0 or 1 each).
  std::size_t approximator_builds() const { return approximator_builds_; }
  std::size_t stencil_builds() const { return stencil_builds_; }
  // Bytes received from the other processes while planning (the Laplacian's diagonal and flags).
  std::size_t setup_bytes() const { return setup_bytes_; }

 private:
  void plan(RowBlock &block, const Config &config, const ifpm_kernel *kernel, const ParticleLayout &layout,
            const std::vector<std::size_t> &serial_order, std::size_t serial_rows, ifpm_laplacian laplacian,
            const std::string &where);
  // The gradients of k fields (f particle-major, in layout order) at the block's rows:
  // (last - first) rows of k*dim values, in the plan's scratch.
  const double *block_gradient(const double *f, std::size_t k);

  const Distribution &distribution_;
  std::size_t n_, dim_;
  bool div_grad_ = false, pair_laplacian_ = false;
  RowBlock gradient_;
  // The pair-form Laplacian's plan (gradient_ itself when no particle is fixed), on the
  // particles in laplacian_order_ (free first), its rows the first `free_` of them.
  RowBlock own_laplacian_;
  RowBlock *laplacian_ = nullptr;
  std::vector<std::size_t> laplacian_order_;  // empty: the layout's own order
  std::size_t free_ = 0;
  double largest_diagonal_ = 0;
  std::size_t inconsistent_ = 0;
  std::size_t approximator_builds_ = 0, stencil_builds_ = 0, setup_bytes_ = 0;
  // the Laplacian's rows (in laplacian_order_); div(grad u) scratch
  std::vector<double> ordered_lap_, block_lap_;
  std::vector<double> first_gradient_;
};

}  // namespace ifpm::scene

#endif
