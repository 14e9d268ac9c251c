/**
 * @file ifpm_particles.h
 * @brief Particle sets: positions and volumes of n particles in 1, 2 or 3 dimensions.
 *
 * Positions are interleaved point-major: particle i, coordinate d is at x[i*dim + d].
 * The set copies what it is given; it never keeps a caller's pointer. Volumes default to 1.
 * SPH and FPM weight neighbours by their volumes; IFPM does not use them.
 */
#ifndef IFPM_PARTICLES_H
#define IFPM_PARTICLES_H

#include <stddef.h>
#include <ifpm/ifpm_export.h>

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

/** @brief The n*dim positions, owned by the set (NULL if p is NULL). */
IFPM_API const double *ifpm_particles_positions(const ifpm_particles *p);

/** @brief The n volumes, owned by the set (NULL if p is NULL). */
IFPM_API const double *ifpm_particles_volumes(const ifpm_particles *p);

IFPM_END_DECLS

#endif /* IFPM_PARTICLES_H */
