/**
 * @file ifpm_approx.h
 * @brief Approximators: value and gradient of a field sampled on particles, by SPH, FPM or IFPM.
 *
 * The pattern is GSL's interpolation one, planned like FFTW:
 * ifpm_approx_alloc() (cheap) -> ifpm_approx_set_param() -> ifpm_approx_init() (the plan:
 * neighbour search, local systems, their factorisations and condition numbers) ->
 * ifpm_approx_apply() as many times as wanted -> ifpm_approx_free().
 * After the particles move, call ifpm_approx_init() again.
 *
 * Each method reduces to precomputed weights: value_i = sum_j a_ij f_j and
 * grad_i = sum_j b_ij f_j over the particle's stencil, so apply costs one pass over the
 * stencils whatever the method. A const approximator may be applied from several threads.
 * At IFPM_PARAM_ORDER = 2 (fpm, ifpm) the plan also holds Hessian weights:
 * ifpm_approx_apply_hessian().
 */
#ifndef IFPM_APPROX_H
#define IFPM_APPROX_H

#include <stddef.h>
#include <ifpm/ifpm_export.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

IFPM_BEGIN_DECLS

/** Opaque method type (a table of functions). */
typedef struct ifpm_approx_type ifpm_approx_type;

/** Plain SPH: f_i = sum_j f_j W(x_i-x_j) V_j, grad_i = sum_j f_j gradW(x_i-x_j) V_j (self included). */
IFPM_API extern const ifpm_approx_type *ifpm_approx_sph;
/** FPM (Liu, Xie & Liu 2005), eq. (4)/(5): basis W and dW/dx_d over the support, self included
    (order 2: W, dW/dx_d and d2W/dx_a dx_b). */
IFPM_API extern const ifpm_approx_type *ifpm_approx_fpm;
/** IFPM (the paper), eq. (11)/(12): Taylor fit through the dim+1 nearest other particles, or in
    2D and 3D where those lie to one side a nearby stencil that extrapolates less
    (IFPM_PARAM_STENCIL_SEARCH); order 2: a quadratic fit through the (dim+1)(dim+2)/2 nearest
    (a lattice's equidistant shell completed symmetrically), repaired where its system or the
    rounding its Hessian rows amplify is too large (doc/stability.md). */
IFPM_API extern const ifpm_approx_type *ifpm_approx_ifpm;

/**
 * @brief Look a method up by name: "sph", "fpm", "ifpm".
 * @return the type, or NULL if name is NULL or unknown (IFPM_EINVAL in ifpm_last_error()).
 */
IFPM_API const ifpm_approx_type *ifpm_approx_type_by_name(const char *name);

/** Opaque approximator. */
typedef struct ifpm_approx ifpm_approx;

/**
 * @brief Allocate an approximator of method T in dim dimensions.
 * @param T a method type
 * @param dim 1, 2 or 3
 * @param k kernel: required for sph and fpm (same dim), may be NULL for ifpm. The approximator
 *          keeps its own copy; the caller may free k at once. IFPM uses neither a kernel nor
 *          the particles' volumes (they cancel, the paper's eq. 8-11): a kernel given to ifpm
 *          is checked and kept but changes nothing.
 * @return the approximator, or NULL with the reason in ifpm_last_error(). Complexity O(1).
 */
IFPM_API ifpm_approx *ifpm_approx_alloc(const ifpm_approx_type *T, size_t dim, const ifpm_kernel *k);

/** @brief Free an approximator and its plan; NULL is a no-op. */
IFPM_API void ifpm_approx_free(ifpm_approx *a);

/**
 * @brief Forget the plan but keep its memory for the next init.
 *
 * Afterwards a is as after ifpm_approx_alloc() with the same parameters (apply and diagnostics
 * return IFPM_ESTATE until the next init), except that it holds one plan's worth of memory, the
 * cleared plan's, which the next init builds in without faulting in fresh pages. Memory held
 * drops from up to two plans' worth to one, and the last init's temporaries are freed. For a code that keeps a spare approximator beside
 * the one in use (to fall back to the plan in use if a new init fails elsewhere, as libifpm_mpi
 * does), clearing the spare before its init keeps both at one plan each. NULL is a no-op.
 * Cannot fail. Complexity O(blocks of the plan).
 */
IFPM_API void ifpm_approx_clear(ifpm_approx *a);

/** @brief Name of the method, "sph", "fpm" or "ifpm" (NULL if a is NULL). */
IFPM_API const char *ifpm_approx_name(const ifpm_approx *a);

/** @brief Dimension of the approximator (0 if a is NULL). */
IFPM_API size_t ifpm_approx_dim(const ifpm_approx *a);

/** Parameters of an approximator (keys of ifpm_approx_set_param()). */
typedef enum {
  IFPM_PARAM_ORDER = 1,    /**< Taylor order: 1 (value and gradient, the default) or 2 (fpm and ifpm: value, gradient and Hessian, exact for quadratics; see ifpm_approx_apply_hessian()). set_param refuses 2 for sph (IFPM_EINVAL) */
  IFPM_PARAM_COND_MAX = 2, /**< condition number (1-norm, scaled system) above which a particle's system is degenerate; default 1e8 */
  IFPM_PARAM_THREADS = 3,  /**< OpenMP threads for init and apply; 0 = OpenMP default (the default). Accepted but ignored by a library built without OpenMP (meson -Dopenmp=disabled), which runs on the calling thread */
  IFPM_PARAM_STRICT = 4,   /**< 1: init fails with IFPM_ESING when a particle could not be given a full-order answer (a flag other than STENCIL_REPAIRED: ILL_CONDITIONED, REDUCED_ORDER, ISOLATED) instead of falling back; an IFPM stencil repaired to full order passes, even from a singular nearest set; default 0 */
  IFPM_PARAM_STENCIL_COND = 5, /**< condition number above which a stencil is repaired: IFPM replaces its nearest set by a better one (STENCIL_REPAIRED), FPM retries a wider support (SUPPORT_REPAIR, SUPPORT_WIDENED), at order 2 above 10 times this value (order-2 systems of the same support read 6-7 times higher); default 100 (min with COND_MAX applies) */
  IFPM_PARAM_LAPLACIAN = 6, /**< the operator of ifpm_approx_apply_laplacian(), an ifpm_laplacian value; default IFPM_LAPLACIAN_AUTO */
  IFPM_PARAM_SUPPORT_NEIGHBOURS = 7, /**< sph, fpm: k >= 1 gives each particle (and target) the support SUPPORT_FACTOR times the distance to its k-th nearest other particle, the kernel's shape scaled to it (h_i = support / the kernel's support ratio); 0 (the default): the particles' smoothing lengths, else the kernel's h. init fails with IFPM_EINVAL if k > n - 1. Where k particles coincide (a k-th distance of 0) the kernel's h is used. Ignored by ifpm */
  IFPM_PARAM_SUPPORT_FACTOR = 8, /**< the factor of SUPPORT_NEIGHBOURS: finite and > 1, default 1.5 */
  IFPM_PARAM_SUPPORT_REPAIR = 9, /**< fpm: 1 (the default) retries a particle whose support holds too few neighbours (no more points than unknowns, or neighbours that together weigh less than a quarter of the particle itself) or whose system is above min(STENCIL_COND, COND_MAX) (min(10 STENCIL_COND, COND_MAX) at order 2) with supports 1.25, 1.25^2, ... 1.25^8 times wider, before any fallback: the first that passes is kept, else the best tried (one not too sparse first, then the lowest condition number). A particle given a wider support is flagged IFPM_FLAG_SUPPORT_WIDENED; particles that pass keep their weights bit for bit. Costs one more neighbour search and solve per retry, for the few particles retried. 0: no retry (the 0.1 behaviour). Ignored by sph and ifpm */
  IFPM_PARAM_STENCIL_SEARCH = 10, /**< ifpm, order 1, 2D and 3D: 1 (the default): a particle whose nearest dim+1 set extrapolates (its truncation length, the gradient's error per unit Hessian, above 0.75 (2D) or 1.05 (3D) times the nearest distance) takes the stencil of least truncation length among least-squares fits over its 3..12 (16 in 3D) nearest and, in 2D, other triples of its six nearest: on graded and clustered clouds 4x lower gradient errors, on random sets 20x lower gradient MSE (2D), for about 5x the init instructions (doc/stability.md). 0: the nearest dim+1 set as in the paper (the 0.1 behaviour), repaired only above STENCIL_COND. Uniform grids keep the nearest set either way (but for their corner nodes) */
  IFPM_PARAM_MAX_ENUM = 2147483647, /**< not a parameter: makes every int a valid ifpm_param value, so an unknown key is an error, not undefined behaviour */
} ifpm_param;

/** Values of IFPM_PARAM_LAPLACIAN: the Laplacian ifpm_approx_apply_laplacian() applies. */
typedef enum {
  IFPM_LAPLACIAN_AUTO = 0,          /**< the default: at order 1 IFPM_LAPLACIAN_POSITIVE for fpm and ifpm, IFPM_LAPLACIAN_BROOKSHAW for sph; at order 2 the Hessian's trace */
  IFPM_LAPLACIAN_HESSIAN_TRACE = 1, /**< the trace of the order-2 Hessian (ORDER 2 only: IFPM_EINVAL at order 1) */
  IFPM_LAPLACIAN_POSITIVE = 2,      /**< a positive stencil, exact for the Laplacian of quadratics (Seibold 2008): candidates are the kernel's neighbours for sph and fpm, the nearest particles for ifpm */
  IFPM_LAPLACIAN_BROOKSHAW = 3,     /**< SPH's Brookshaw (1985) form over the kernel's neighbours, positive but first order at best (needs a kernel) */
} ifpm_laplacian;

/**
 * @brief Set a parameter. Takes effect at the next ifpm_approx_init().
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a, an unknown key or a value out of range
 *         (ORDER other than 1 or 2, or 2 for sph; COND_MAX or STENCIL_COND not finite or < 1,
 *         THREADS not a whole number in 0..4096, STRICT not 0 or 1, LAPLACIAN not an
 *         ifpm_laplacian value, HESSIAN_TRACE at order 1 ("order 2 only"), BROOKSHAW without a
 *         kernel).
 */
IFPM_API int ifpm_approx_set_param(ifpm_approx *a, ifpm_param key, double value);

/**
 * @brief Read a parameter.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a or value, or an unknown key.
 */
IFPM_API int ifpm_approx_get_param(const ifpm_approx *a, ifpm_param key, double *value);

/**
 * @brief Build the plan for particle set p: neighbours, local systems, weights, diagnostics.
 *
 * Complexity O(n log n) for the neighbour search plus O(n m dim^2) for n particles with m
 * neighbours each. A previous plan is kept if init fails. Memory: a re-init builds in the
 * memory of the plan before the current one (no new pages to fault in when the particles
 * moved), so an approximator initialised more than once holds up to two plans' worth until
 * ifpm_approx_free(). It also keeps the large temporaries of its last init (the spatial order,
 * the sorted copy of the particles, the cell grid: about 80 bytes per particle in 2D) for the
 * next init of the same particle count to reuse.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_EBADLEN if p's dim differs from a's;
 *         IFPM_EINVAL if SUPPORT_NEIGHBOURS exceeds n - 1;
 *         IFPM_ESING in strict mode when a particle could not be given a full-order answer
 *         (the message names the lowest such index);
 *         IFPM_EDOM if the positions span too large a range to square, or volumes and h are
 *         so extreme that a weight overflows; IFPM_ENOMEM.
 */
IFPM_API int ifpm_approx_init(ifpm_approx *a, const ifpm_particles *p);

/**
 * @brief Build the plan to evaluate at m targets from the n particles of sources.
 *
 * targets: m*dim finite positions, point-major (copied), anywhere: SPH sums the sources in the
 * target's support, FPM solves its moment system at the target, IFPM fits value and gradient
 * through the dim+1 nearest sources (order 2: value, gradient and Hessian through the
 * (dim+1)(dim+2)/2 nearest; there is no f at a point that is no particle), each with
 * the same fallbacks and flags as at a particle; a target outside the sources' bounding box is
 * flagged IFPM_FLAG_EXTRAPOLATED, and its outputs are finite. Or targets NULL: the first m
 * particles of sources (owned particles first, ghosts after them), whose rows then equal a
 * full init's bit for bit, at the cost of the m targets only (plus the search over all n).
 * ifpm_approx_init(a, p) is ifpm_approx_init_targets(a, p, NULL, n).
 *
 * Afterwards apply functions read n source values and write m rows; ifpm_approx_size(),
 * ifpm_approx_diagnostics() and ifpm_approx_count_flagged() count targets.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a or sources, m = 0, m > n with NULL targets;
 *         IFPM_EBADLEN if the dims differ; IFPM_EDOM naming the first NaN/Inf target
 *         coordinate, or as ifpm_approx_init(); IFPM_ESING in strict mode (naming the target);
 *         IFPM_ENOMEM. A previous plan is kept if init fails.
 *         Complexity O((n + m) log n) for the search plus O(m s dim^2), s neighbours per target.
 */
IFPM_API int ifpm_approx_init_targets(ifpm_approx *a, const ifpm_particles *sources, const double *targets, size_t m);

/**
 * @brief Apply the plan to a field.
 * @param a an initialised approximator
 * @param f n finite values at the particles (in the order of the particle set; the sources
 *        after ifpm_approx_init_targets())
 * @param value output, one value per row (n, or m targets; may be NULL)
 * @param grad output, dim gradient components per row, point-major (may be NULL)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a or f; IFPM_ESTATE before init; IFPM_EDOM
 *         naming the first NaN/Inf in f, or when max |f| is so large (near DBL_MAX) that an
 *         output could overflow. Outputs are always finite. Nothing is written on failure.
 *         Allocates only on a thread's first call (a per-thread copy of f in the plan's
 *         spatial order, reused afterwards; IFPM_ENOMEM if that fails).
 *         Complexity O(n m).
 */
IFPM_API int ifpm_approx_apply(const ifpm_approx *a, const double *f, double *value, double *grad);

/**
 * @brief Apply the plan to k fields in one pass over the weights (a velocity, several species).
 *
 * Fields are particle-major: field c at particle i is f[i*k + c]; a vector field stored as
 * v[i*dim + d] is applied with k = dim and gives its gradient tensor,
 * grad[(i*dim + c)*dim + d] = d v_c / d x_d. The results equal, bit for bit, k calls of
 * ifpm_approx_apply() on the separated fields; the weights are read once for up to 4 fields
 * (then once per 4).
 * @param a an initialised approximator
 * @param k number of fields, >= 1
 * @param f n*k finite values
 * @param value output, n*k values, value[i*k + c] (may be NULL)
 * @param grad output, n*k*dim components, grad[(i*k + c)*dim + d] (may be NULL)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a or f, k = 0, or n*k*(dim+1) beyond size_t;
 *         IFPM_ESTATE before init; IFPM_EDOM naming the first NaN/Inf as f[i*k + c] (its flat
 *         index), or a max |f| that could overflow. Nothing is written on failure.
 *         Allocates only when a thread's buffer must grow (n*min(k, 4) doubles).
 *         Complexity O(n m k).
 */
IFPM_API int ifpm_approx_apply_many(const ifpm_approx *a, size_t k, const double *f, double *value, double *grad);

/**
 * @brief Apply a plan of order 2 for the Hessian of a field.
 *
 * FPM of order 2 and IFPM of order 2 recover value, gradient and Hessian exactly for quadratic
 * fields; ifpm_approx_apply() on the same plan gives the order-2 value and gradient.
 * @param a an approximator initialised with IFPM_PARAM_ORDER = 2
 * @param f n finite values at the particles (the sources after ifpm_approx_init_targets())
 * @param hess output, dim(dim+1)/2 components per row, upper triangle row by row:
 *        1D xx; 2D xx xy yy; 3D xx xy xz yy yz zz (row i at hess[i * dim(dim+1)/2])
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a, f or hess, or a plan of order 1; IFPM_ESTATE
 *         before init; IFPM_EDOM as ifpm_approx_apply(). Nothing is written on failure.
 *         Complexity O(n m).
 */
IFPM_API int ifpm_approx_apply_hessian(const ifpm_approx *a, const double *f, double *hess);

/**
 * @brief Apply the plan's Laplacian (IFPM_PARAM_LAPLACIAN) to a field.
 *
 * At order 2 (IFPM_LAPLACIAN_AUTO or HESSIAN_TRACE) it is the trace of the plan's Hessian,
 * exact for every quadratic, at any row (target points included), with nothing built on first
 * use. At order 1 the operator has the pair form lap_i = sum_j w_ij (f_j - f_i) with w_ij >= 0
 * (positive or Brookshaw's; doc/methods.md): it vanishes on constants, and explicit Euler on
 * du/dt = D lap u keeps the maximum principle for D dt <= 1 / max_i sum_j w_ij (see
 * ifpm_approx_laplacian_diagnostics()). The positive stencil is exact for the Laplacian of
 * every quadratic where the neighbours admit one (all but a few rows on faces and in sparse
 * spots; those are flagged IFPM_FLAG_LAPLACIAN_INCONSISTENT).
 *
 * The stencil is built on the plan's first apply_laplacian() (or laplacian_diagnostics()),
 * not at init, so plans used for gradients only never pay for it; that first call costs a
 * neighbour search and, for the positive stencil, a small quadratic program per row. Several
 * threads may call this on one const plan at once: one builds, the others wait, and all get the
 * same result. Rows are those of the plan: every particle after ifpm_approx_init(), the first m
 * (bit for bit a full init's rows) after ifpm_approx_init_targets() with targets NULL.
 * @param a an initialised approximator
 * @param f n finite values at the particles (the sources)
 * @param lap output, one value per row (n, or m)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a, f or lap, or an order-1 plan made with target
 *         points (ifpm_approx_init_targets() with targets not NULL: the pair-form Laplacian is
 *         defined at particles only); IFPM_ESTATE before init; IFPM_EDOM naming the first NaN/Inf in f,
 *         or a max |f| that could overflow; IFPM_ENOMEM if building the stencil fails (the next
 *         call tries again). Nothing is written on failure.
 *         Complexity: O(n s) for s stencil entries per row, after the first call.
 */
IFPM_API int ifpm_approx_apply_laplacian(const ifpm_approx *a, const double *f, double *lap);

/**
 * @brief The Laplacian's diagonal and flags per row (building its stencil as apply_laplacian does).
 * @param a an initialised approximator (particle rows, as for ifpm_approx_apply_laplacian())
 * @param diagonal output, one value per row (may be NULL): sum_j w_ij, minus the coefficient
 *        of f_i in lap_i; explicit Euler keeps the maximum principle for D dt max_i diagonal_i <= 1
 * @param flags output, one value per row (may be NULL): IFPM_FLAG_LAPLACIAN_INCONSISTENT or 0
 * @return IFPM_SUCCESS; the errors of ifpm_approx_apply_laplacian() but those about f.
 */
IFPM_API int ifpm_approx_laplacian_diagnostics(const ifpm_approx *a, double *diagonal, unsigned *flags);

/** Per-particle diagnostic flags of the last init (bits, see ifpm_approx_diagnostics()). */
enum {
  IFPM_FLAG_OK = 0,                    /**< the method's own system was solved as such */
  IFPM_FLAG_ILL_CONDITIONED = 1u << 0, /**< condition number above COND_MAX, or (fpm, ifpm) a gradient not resolved: its weights amplify the rounding of f or of the positions beyond the limits of doc/stability.md, "Resolved rows" (a support flat to rounding): fallback used */
  IFPM_FLAG_STENCIL_REPAIRED = 1u << 1,/**< IFPM: the nearest set was above STENCIL_COND or singular (order 2: or its Hessian amplified rounding beyond a limit), another was chosen; alone, the answer is still of full order (strict mode accepts it) */
  IFPM_FLAG_REDUCED_ORDER = 1u << 2,   /**< gradient could not be recovered: value only */
  IFPM_FLAG_ISOLATED = 1u << 3,        /**< no neighbour besides itself */
  IFPM_FLAG_EXTRAPOLATED = 1u << 4,    /**< a target outside the sources' bounding box (ifpm_approx_init_targets()); alone, still of full order */
  IFPM_FLAG_LAPLACIAN_INCONSISTENT = 1u << 5, /**< ifpm_approx_laplacian_diagnostics() only: the positive stencil could not be made exact for quadratics; the row is the positive one nearest to that (stable, not consistent) */
  IFPM_FLAG_SUPPORT_WIDENED = 1u << 6,  /**< fpm: the particle's support was widened (IFPM_PARAM_SUPPORT_REPAIR); alone, the answer is of full order (strict mode accepts it) */
};

/**
 * @brief Per-particle condition numbers and flags of the last init.
 * @param a an initialised approximator
 * @param cond output, n values (may be NULL): 1-norm condition number of the scaled local
 *        system that was first tried (1 for SPH; +Inf where it was singular)
 * @param flags output, n values (may be NULL): IFPM_FLAG_* bits
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL a; IFPM_ESTATE before init.
 */
IFPM_API int ifpm_approx_diagnostics(const ifpm_approx *a, double *cond, unsigned *flags);

/** @brief Number of particles with any flag set in the last init (0 if a is NULL or not initialised). */
IFPM_API size_t ifpm_approx_count_flagged(const ifpm_approx *a);

/** @brief Number of rows of the last init: its targets, the particles after ifpm_approx_init() (0 if a is NULL or not initialised). */
IFPM_API size_t ifpm_approx_size(const ifpm_approx *a);

/** @brief Number of source values apply reads: the particles of the last init (0 if a is NULL or not initialised). */
IFPM_API size_t ifpm_approx_sources(const ifpm_approx *a);

/** @brief Total number of (particle, neighbour) weights in the plan (0 before init). */
IFPM_API size_t ifpm_approx_stencil_entries(const ifpm_approx *a);

/**
 * @brief Which build of the hot loops this process runs, a diagnostic (all give the same bits).
 *
 * "baseline" (the x86-64 baseline, and every other architecture), "avx2" (apply's stencil pass
 * and FPM's moment and weight loops built for AVX2) or "avx512vl" (those, and apply's pass for
 * several fields built for AVX-512VL): the highest the CPU has, capped by the environment
 * variable IFPM_SIMD ("baseline" or "avx2"; any other value caps nothing). Decided once per
 * process, at the first call of this function or the first init or apply that needs it:
 * changing IFPM_SIMD afterwards changes nothing.
 * @return a static string, never NULL.
 */
IFPM_API const char *ifpm_simd_path(void);

IFPM_END_DECLS

#endif /* IFPM_APPROX_H */
