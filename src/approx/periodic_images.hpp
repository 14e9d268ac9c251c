// Periodic domains by images: a periodic set's plan is built on its particles plus their copies
// shifted by whole periods that lie within a reach of the box, and the copies' slots are then
// folded back onto the particles they copy. Every method, order and operator sees
// minimum-image offsets without a line of its own, and a row's stencil and weights are those
// the method computes on the infinite periodic set, as long as the row reads nothing farther
// than the reach; init finds a reach that covers every row, and refuses one of half a period
// or more (a particle would then meet its own image).
#ifndef IFPM_APPROX_PERIODIC_IMAGES_HPP
#define IFPM_APPROX_PERIODIC_IMAGES_HPP

#include <cstddef>
#include <vector>

#include "approx/method.hpp"

namespace ifpm {

struct PeriodicImages {
  ifpm_particles particles;       // the n particles first (indices kept), then their images
  std::vector<index_t> original;  // per particle of `particles`: the one it copies
  // Ties in distance broken by position (the last axis first) rather than by index, so that a
  // lattice's stencils are the same at the faces as inside: index order does not survive the
  // wrap. Per particle of `particles`.
  std::vector<index_t> tie_rank;
  double reach = 0;
};

// The particles of p and their images within `reach` of the box on its periodic axes, with
// their tie ranks if `ranks` (else tie_rank is empty). May throw std::bad_alloc.
PeriodicImages periodic_images(const ifpm_particles &p, double reach, bool ranks = true);

// Whether a's plan on p at these targets asks for nearest particles, whose ties the images' tie
// ranks break (IFPM, targets, supports of the particles' own).
bool plan_needs_tie_ranks(const Approximator &a, const ifpm_particles &p, const double *targets);

// How far a's rows at the particles of p, or at the m targets (null: at the particles), may
// read: the support (widened as far as the support repair goes) of kernel methods, the distance
// to the farthest candidate IFPM may look at. Found on images of a growing reach; returns the
// images of the final reach, or an empty set (reach 0) with the status of a reach of half a
// period or more (messages name fn). May throw std::bad_alloc.
int images_for_plan(const Approximator &a, const ifpm_particles &p, const double *targets, std::size_t m,
                    const char *fn, PeriodicImages &images);

// Whether every row of a's plan, built on images, read within images.reach (the distance from
// the row's point, a target or, targets null, a particle, to its stencil's entries and its
// reference), checked on the rows whose reach images_for_plan could not bound: IFPM's repaired
// ones (a repair walks past the candidates), a kernel method's isolated targets (the nearest
// source's value). The others read what the reach holds by construction.
bool plan_within_reach(const Approximator &a, const PeriodicImages &images, const double *targets);

// The plan built on images read as a plan on the n particles: every slot of an image reads its
// original's value.
void fold_images(Plan &plan, const PeriodicImages &images, std::size_t n);

// The shortest period of the box's periodic axes (+Inf if none).
double smallest_period(const PeriodicBox &box, std::size_t dim);

// The refusal of a reach of half a period or more on some periodic axis of box (IFPM_EINVAL,
// naming the axis), or IFPM_SUCCESS.
int check_reach(const PeriodicBox &box, std::size_t dim, double reach, const char *fn);

}  // namespace ifpm

#endif
