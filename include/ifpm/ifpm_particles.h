/**
 * @file ifpm_particles.h
 * @brief Particle sets: positions and volumes of n particles in 1, 2 or 3 dimensions.
 *
 * Positions are interleaved point-major: particle i, coordinate d is at x[i*dim + d].
 * The set copies what it is given; it never keeps a caller's pointer. Volumes default to 1.
 * SPH and FPM weight neighbours by their volumes; IFPM does not use them.
 * A set may carry a smoothing length per particle, which SPH and FPM then use in place of
 * the kernel's h (ifpm_particles_set_smoothing_lengths()).
 */
#ifndef IFPM_PARTICLES_H
#define IFPM_PARTICLES_H

#include <stddef.h>
#include <ifpm/ifpm_export.h>
#include <ifpm/ifpm_kernel.h>

IFPM_BEGIN_DECLS

/** Opaque particle set. */
typedef struct ifpm_particles ifpm_particles;

/**
 * @brief Allocate a set of n particles in dim dimensions, all at the origin, volumes 1.
 * @param dim 1, 2 or 3
 * @param n number of particles, > 0
 * @return the set, or NULL (invalid dim or n: IFPM_EINVAL; out of memory: IFPM_ENOMEM) with
 *         the reason in ifpm_last_error(). Complexity O(n).
 */
IFPM_API ifpm_particles *ifpm_particles_alloc(size_t dim, size_t n);

/** @brief Free a particle set; NULL is a no-op. */
IFPM_API void ifpm_particles_free(ifpm_particles *p);

/** @brief Dimension of the set (0 if p is NULL). */
IFPM_API size_t ifpm_particles_dim(const ifpm_particles *p);

/** @brief Number of particles (0 if p is NULL). */
IFPM_API size_t ifpm_particles_size(const ifpm_particles *p);

/**
 * @brief Copy n*dim coordinates into the set.
 * @param p the set
 * @param x n*dim finite doubles, point-major
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_EDOM naming the first NaN/Inf entry.
 *         On failure the set is unchanged.
 */
IFPM_API int ifpm_particles_set_positions(ifpm_particles *p, const double *x);

/**
 * @brief Copy n particle volumes (lengths in 1D, areas in 2D) into the set.
 * @param p the set
 * @param v n finite doubles, each > 0
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_EDOM naming the first bad entry.
 */
IFPM_API int ifpm_particles_set_volumes(ifpm_particles *p, const double *v);

/**
 * @brief Give every particle the same volume v.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_EDOM if v is not finite and > 0.
 */
IFPM_API int ifpm_particles_volumes_uniform(ifpm_particles *p, double v);

/**
 * @brief 1D only: set each volume to the particle's Voronoi cell length clipped to [lo, hi].
 *
 * With particles sorted, V_1 = (x_1 + x_2)/2 - lo, V_k = (x_{k+1} - x_{k-1})/2,
 * V_n = hi - (x_{n-1} + x_n)/2; particles need not be given sorted. A single particle gets hi - lo.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL or dim != 1; IFPM_EDOM if lo, hi are not finite,
 *         lo >= hi, a particle lies outside [lo, hi] or a cell length is not > 0 (three or
 *         more coincident particles: two split their cell). Complexity O(n log n).
 */
IFPM_API int ifpm_particles_volumes_voronoi1d(ifpm_particles *p, double lo, double hi);

/**
 * @brief Give each particle its own smoothing length, or (h NULL) go back to the kernel's h.
 *
 * Kernel methods (sph, fpm) then gather: particle i's stencil is built with W(x - x_i; h_i),
 * the kernel object giving only the shape, so particle i's support is the kernel's support
 * ratio times h_i. At a target that is no particle (ifpm_approx_init_targets()) the smoothing
 * length of the nearest source is used. IFPM has no kernel and ignores them. The Laplacians
 * follow them too: the pair forms (IFPM_LAPLACIAN_POSITIVE, IFPM_LAPLACIAN_BROOKSHAW) gather
 * row i with W(.; h_i), the order-2 Hessian trace comes from the plan.
 * @param p the set
 * @param h n finite doubles, each > 0 with h^(dim+2) in [1e-300, 1e300] (so that W, its
 *        gradient and its Hessian stay finite), or NULL to remove them
 * @return IFPM_SUCCESS; IFPM_EINVAL for a NULL p; IFPM_EDOM naming the first bad entry.
 *         On failure the set is unchanged. Complexity O(n).
 */
IFPM_API int ifpm_particles_set_smoothing_lengths(ifpm_particles *p, const double *h);

/** @brief The n smoothing lengths, owned by the set; NULL until set (or if p is NULL). */
IFPM_API const double *ifpm_particles_smoothing_lengths(const ifpm_particles *p);

/**
 * @brief Volumes from the kernel's number density: V_i = 1 / sum_j W(x_i - x_j; h_i), in any dimension.
 *
 * The sum runs over the particles within particle i's support, i included, with h_i the
 * particle's smoothing length if the set has them, else the kernel's h. For mesh nodes or
 * scattered points that come without volumes; on a uniform grid with h about the spacing the
 * result is close to the cell volume (the kernel's discrete normalisation error).
 * @param p the set (its dim must be the kernel's)
 * @param k the kernel whose shape (and h, without per-particle lengths) is used
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_EBADLEN if dims differ; IFPM_EDOM if a
 *         volume would not be finite (the set's extent squared overflows). On failure the set is
 *         unchanged. Complexity O(n log n + n m), m the mean neighbour count.
 */
IFPM_API int ifpm_particles_volumes_from_density(ifpm_particles *p, const ifpm_kernel *k);

/**
 * @brief The particles' concentration gradient for particle shifting (added in 0.3).
 *
 * grad C_i = sum_j V_j (1 + R (W_ij / W(spacing))^4) grad W(x_i - x_j; h_i), with Lind et al.
 * (2012)'s anti-clumping term, R = 0.2: the gradient of C_i = sum_j V_j W_ij, plus a repulsion
 * between particles closer than spacing, which keeps a flow's stretched and squeezed particles
 * spread where C alone would not see it (C is blind to an area-preserving squeeze). A shift
 * delta x_i = -D grad C_i moves particles towards uniform spacing. The sums run as in
 * ifpm_particles_volumes_from_density() (supports, smoothing lengths, periodic images).
 * @param p the set, with its volumes
 * @param k the kernel whose shape (and h, without per-particle lengths) is used
 * @param spacing the particles' mean spacing (> 0), where the anti-clumping term is R
 * @param grad output, n*dim values, point-major
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL, a spacing that is not finite and > 0, or a
 *         support of half a period or more; IFPM_EBADLEN if dims differ; IFPM_EDOM if a sum is
 *         not finite. Nothing is written on failure. Complexity O(n log n + n m).
 */
IFPM_API int ifpm_particles_concentration_gradient(const ifpm_particles *p, const ifpm_kernel *k, double spacing, double *grad);

/** @brief The n*dim positions, owned by the set (NULL if p is NULL). */
IFPM_API const double *ifpm_particles_positions(const ifpm_particles *p);

/** @brief The n volumes, owned by the set (NULL if p is NULL). */
IFPM_API const double *ifpm_particles_volumes(const ifpm_particles *p);

/**
 * @brief Make axes of the set periodic (added in 0.3).
 *
 * Bit d of axes makes axis d periodic with period hi[d] - lo[d]; entries of lo and hi on axes
 * that are not periodic are ignored; axes = 0 removes periodicity (lo and hi may then be NULL).
 * Positions anywhere are taken modulo the period: the set's positions are wrapped into
 * [lo, hi) now, and so are those ifpm_particles_set_positions() copies later. Distances and
 * offsets x_j - x_i are then the minimum image, for every method, order, targets (also wrapped),
 * ifpm_approx_apply_many() and the Laplacians: init builds on the particles' images within the
 * reach of the faces (doc/methods.md, "Periodic domains"). ifpm_approx_init() refuses, with
 * IFPM_EINVAL naming the axis, a support or stencil reach of half the period or more.
 * @param p the set
 * @param axes bit d: axis d is periodic; 0: no axis is
 * @param lo dim values (NULL allowed when axes = 0): the box's lower bounds
 * @param hi dim values (NULL allowed when axes = 0): the box's upper bounds
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL p, a bit at or above dim, NULL lo or hi with
 *         axes != 0, or lo[d] >= hi[d] or a non-finite bound on a periodic axis (the message names
 *         the axis). On failure the set is unchanged.
 */
IFPM_API int ifpm_particles_set_periodic(ifpm_particles *p, unsigned axes, const double *lo, const double *hi);

/**
 * @brief The periodic axes of the set (bit d: axis d), 0 if none or p is NULL (added in 0.3).
 * @param p the set
 * @param lo if not NULL, dim values: the box's lower bounds (0 on axes that are not periodic)
 * @param hi if not NULL, dim values: the box's upper bounds (0 on axes that are not periodic)
 */
IFPM_API unsigned ifpm_particles_periodic(const ifpm_particles *p, double *lo, double *hi);

IFPM_END_DECLS

#endif /* IFPM_PARTICLES_H */
