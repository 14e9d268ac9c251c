/**
 * @file ifpm_mpi.h
 * @brief Distributed-memory approximators (library libifpm_mpi, pkg-config ifpm-mpi).
 *
 * The particles are spread over the ranks of an MPI communicator, in any split: each rank
 * passes the particles it holds, in its own order. The library balances them spatially
 * (recursive coordinate bisection), gives every rank the ghost particles its stencils reach
 * (halos) and builds one libifpm plan per rank. Results equal those of libifpm on the union of
 * all ranks' particles (rank 0's in its order, then rank 1's, ...) to 1e-13 relative, for any
 * number of ranks and any split; IFPM's distance ties are broken as in the union.
 *
 * Every function is collective over the communicator and returns the same status on every
 * rank: bad input on one rank is an error on all, and ifpm_mpi_last_error() gives every rank
 * the same message, which names the rank and the local index. Only a NULL handle is an error
 * on its own rank alone (there is no communicator to agree over).
 *
 * This header is not included by ifpm.h, since it needs mpi.h. Fortran calls these functions
 * through the module ifpm_mpi (bindings/fortran/ifpm_mpi.f90), which passes the communicator as
 * a Fortran handle to ifpm_mpi_approx_alloc_fcomm(); Python through ifpm.mpi, with an mpi4py
 * communicator (doc/distributed.md).
 */
#ifndef IFPM_MPI_H
#define IFPM_MPI_H

#include <mpi.h>
#include <stddef.h>
#include <ifpm/ifpm_approx.h>
#include <ifpm/ifpm_scene.h>

/** Marks a function as part of the exported ABI of libifpm_mpi.so. */
#if defined(IFPM_BUILDING_MPI_LIBRARY) && defined(__GNUC__)
#define IFPM_MPI_API __attribute__((visibility("default")))
#else
#define IFPM_MPI_API
#endif

IFPM_BEGIN_DECLS

/** Opaque distributed approximator. */
typedef struct ifpm_mpi_approx ifpm_mpi_approx;

/**
 * @brief Allocate a distributed approximator of method T in dim dimensions over comm.
 *
 * Collective. comm is duplicated (the approximator's messages never mix with the caller's);
 * T, dim and k as for ifpm_approx_alloc(), and the same on every rank.
 * @return the approximator on every rank, or NULL on every rank with the reason in
 *         ifpm_mpi_last_error() (IFPM_EINVAL for MPI_COMM_NULL or bad T/dim/k on any rank).
 */
IFPM_MPI_API ifpm_mpi_approx *ifpm_mpi_approx_alloc(MPI_Comm comm, const ifpm_approx_type *T, size_t dim, const ifpm_kernel *k);

/**
 * @brief ifpm_mpi_approx_alloc() for a Fortran communicator handle, converted by MPI_Comm_f2c().
 *
 * For bindings, where the communicator is an integer: `use mpi`'s MPI_COMM_WORLD, mpi_f08's
 * comm%MPI_VAL, mpi4py's comm.py2f(). Collective, as ifpm_mpi_approx_alloc().
 * @return the approximator on every rank, or NULL on every rank with the reason in
 *         ifpm_mpi_last_error(); a handle that names no communicator (MPI_Comm_f2c() gives
 *         MPI_COMM_NULL or a null handle) is IFPM_EINVAL on its own rank alone.
 */
IFPM_MPI_API ifpm_mpi_approx *ifpm_mpi_approx_alloc_fcomm(MPI_Fint comm, const ifpm_approx_type *T, size_t dim, const ifpm_kernel *k);

/** @brief Free the approximator (collective: frees the duplicated communicator); NULL is a no-op. */
IFPM_MPI_API void ifpm_mpi_approx_free(ifpm_mpi_approx *a);

/**
 * @brief Set a parameter, as ifpm_approx_set_param(). Collective. Takes effect at the next init.
 * @return IFPM_SUCCESS; IFPM_EINVAL (on every rank) if any rank's key or value is refused.
 */
IFPM_MPI_API int ifpm_mpi_approx_set_param(ifpm_mpi_approx *a, ifpm_param key, double value);

/**
 * @brief Build the distributed plan for the particles all ranks hold. Collective.
 * @param a the approximator
 * @param n_local number of particles this rank passes (0 allowed; not 0 on every rank)
 * @param x n_local*dim finite positions, point-major (may be NULL if n_local is 0)
 * @param volumes n_local finite volumes > 0, or NULL for 1
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL x with n_local > 0, no particle on any rank,
 *         2^32 particles or more; IFPM_EDOM naming the rank and the first NaN/Inf coordinate
 *         or bad volume, or as ifpm_approx_init(); IFPM_ESING in strict mode, naming the rank
 *         and local index of the lowest degenerate particle of the union; IFPM_ENOMEM.
 *         A previous plan is kept if init fails. Memory: a re-init (particles that moved)
 *         builds in the memory of the plan before the current one, so an approximator
 *         initialised more than once holds up to two plans' worth until freed.
 */
IFPM_MPI_API int ifpm_mpi_approx_init(ifpm_mpi_approx *a, size_t n_local, const double *x, const double *volumes);

/**
 * @brief Apply the plan to a field. Collective.
 *
 * Unlike ifpm_approx_apply(), not for concurrent calls on one approximator from several threads
 * (a collective on one communicator cannot be concurrent anyway): apply keeps its work arrays
 * in a between calls, so that it allocates nothing after the first.
 * @param a an initialised approximator
 * @param f n_local finite values, in the order and split of init
 * @param value output, n_local values (may be NULL)
 * @param grad output, n_local*dim components, point-major (may be NULL)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL f with n_local > 0; IFPM_ESTATE before init;
 *         IFPM_EDOM naming the rank and the first NaN/Inf in f, or as ifpm_approx_apply().
 *         Nothing is written on failure.
 */
IFPM_MPI_API int ifpm_mpi_approx_apply(const ifpm_mpi_approx *a, const double *f, double *value, double *grad);

/**
 * @brief Apply the plan to k fields at once, as ifpm_approx_apply_many(). Collective.
 *
 * Fields are particle-major, field c at this rank's particle i is f[i*k + c]; the results
 * equal, bit for bit, k calls of ifpm_mpi_approx_apply() on the separated fields, and cost one
 * exchange of k values per particle (each way) instead of k exchanges.
 * @param a an initialised approximator
 * @param k number of fields, >= 1, the same on every rank
 * @param f n_local*k finite values, in the order and split of init
 * @param value output, n_local*k values, value[i*k + c] (may be NULL)
 * @param grad output, n_local*k*dim components, grad[(i*k + c)*dim + d] (may be NULL)
 * @return IFPM_SUCCESS; IFPM_EINVAL for k = 0, NULL f with n_local > 0, or k (dim + 1) values
 *         of the particles one rank exchanges with another beyond an MPI count (2^31 - 1);
 *         IFPM_ESTATE before init; IFPM_EDOM naming the rank and the first NaN/Inf as
 *         f[i*k + c] (its flat index, as ifpm_approx_apply_many()). Nothing is written on failure.
 */
IFPM_MPI_API int ifpm_mpi_approx_apply_many(const ifpm_mpi_approx *a, size_t k, const double *f, double *value, double *grad);

/**
 * @brief Condition numbers and flags of the last init, as ifpm_approx_diagnostics(). Collective.
 * @param a the approximator
 * @param cond output, n_local values (may be NULL)
 * @param flags output, n_local values (may be NULL)
 * @return IFPM_SUCCESS; IFPM_ESTATE before init.
 */
IFPM_MPI_API int ifpm_mpi_approx_diagnostics(const ifpm_mpi_approx *a, double *cond, unsigned *flags);

/** @brief Number of particles this rank passed to the last init (0 before init or for NULL). */
IFPM_MPI_API size_t ifpm_mpi_approx_local_size(const ifpm_mpi_approx *a);

/** @brief Number of particles this rank owns after balancing (0 before init or for NULL). */
IFPM_MPI_API size_t ifpm_mpi_approx_owned(const ifpm_mpi_approx *a);

/** @brief Number of ghost particles this rank received for its stencils (0 before init or for NULL). */
IFPM_MPI_API size_t ifpm_mpi_approx_ghosts(const ifpm_mpi_approx *a);

/**
 * @brief Number of particles this rank sends to other ranks as their ghosts in each apply.
 *
 * A particle within the halo of several ranks counts once for each. Not collective.
 * @return the count of the last init's halo exchange; 0 before init or for NULL.
 */
IFPM_MPI_API size_t ifpm_mpi_approx_halo_size(const ifpm_mpi_approx *a);

/**
 * @brief Bytes this rank sends to other ranks in one ifpm_mpi_approx_apply_many() of k fields.
 *
 * k = 1 is ifpm_mpi_approx_apply(). The sum of the payloads of apply's three exchanges, counted
 * from the last init's plan: f to the owners of this rank's particles held elsewhere (8k bytes
 * each), f to other ranks' ghosts (8k bytes per ifpm_mpi_approx_halo_size()), value and gradient
 * back to the callers of this rank's owned particles passed elsewhere (8k(dim + 1) bytes each).
 * What stays on the rank and MPI's own headers and count exchanges are not counted. Not
 * collective.
 * @return the bytes; 0 before init or for NULL.
 */
IFPM_MPI_API size_t ifpm_mpi_approx_apply_bytes(const ifpm_mpi_approx *a, size_t k);

/** @brief Dimension of the approximator's particles (0 for NULL). */
IFPM_MPI_API size_t ifpm_mpi_approx_dim(const ifpm_mpi_approx *a);

/**
 * @brief Make a check done outside the library collective, as the library's own are. Collective.
 *
 * For bindings and callers that check their arguments (array lengths, say) before a collective
 * call: a rank that returned early would leave the others waiting in it. Every rank passes its
 * own verdict; all get the code of the lowest rank that failed, and its message
 * "where: rank R: reason" in ifpm_mpi_last_error().
 * @param a the approximator whose communicator the ranks agree over
 * @param code IFPM_SUCCESS, or this rank's error code
 * @param where the checking function's name (NULL: "ifpm_mpi_approx_agree")
 * @param reason what this rank found when code is not IFPM_SUCCESS (NULL: ifpm_strerror(code))
 * @return IFPM_SUCCESS if every rank passed IFPM_SUCCESS, else that rank's code on every rank;
 *         IFPM_EINVAL for a NULL a (on its own rank).
 */
IFPM_MPI_API int ifpm_mpi_approx_agree(const ifpm_mpi_approx *a, int code, const char *where, const char *reason);

/**
 * @brief Run a scene distributed over the ranks of comm (before it starts). Collective.
 *
 * Every rank loads the same scene (same file, same overrides) and calls this; then
 * ifpm_scene_start(), ifpm_scene_step() and ifpm_scene_run() are collective over comm. Each
 * rank plans and applies the gradient and Laplacian rows of its contiguous block of the
 * particles, and MPI_Allgatherv gives every rank the whole derivative: the particles and the
 * field stay replicated (O(n) memory per rank), the results equal one process's to rounding.
 * Only rank 0 writes the files of [output]; failures are agreed over the ranks, with the same
 * message on all (doc/distributed.md, "Scenes over MPI"). comm is duplicated; the duplicate is
 * freed with the scene. On one rank this changes nothing.
 * @param s the scene, not started
 * @param comm the communicator
 * @return IFPM_SUCCESS; IFPM_EINVAL for MPI_COMM_NULL or a NULL s on any rank; IFPM_ESTATE if
 *         the scene has started on any rank; IFPM_ENOMEM. The same status on every rank, the
 *         reason in ifpm_mpi_last_error().
 */
IFPM_MPI_API int ifpm_mpi_scene_distribute(ifpm_scene *s, MPI_Comm comm);

/**
 * @brief ifpm_mpi_scene_distribute() for a Fortran communicator handle (MPI_Comm_f2c()).
 *
 * For bindings: Fortran's MPI_COMM_WORLD, mpi4py's comm.py2f(). A handle that names no
 * communicator is IFPM_EINVAL on its own rank alone.
 */
IFPM_MPI_API int ifpm_mpi_scene_distribute_fcomm(ifpm_scene *s, MPI_Fint comm);

/**
 * @brief Code of the last error of an ifpm_mpi_* function in the calling thread.
 * @return IFPM_SUCCESS if none yet; the same code on every rank after a collective failure
 *         (the reason a NULL from ifpm_mpi_approx_alloc() has no other way to tell).
 */
IFPM_MPI_API int ifpm_mpi_last_errno(void);

/**
 * @brief Message of the last error of an ifpm_mpi_* function in the calling thread.
 * @return a thread-local string, empty if none yet; the same text on every rank after a
 *         collective failure.
 */
IFPM_MPI_API const char *ifpm_mpi_last_error(void);

IFPM_END_DECLS

#endif /* IFPM_MPI_H */
