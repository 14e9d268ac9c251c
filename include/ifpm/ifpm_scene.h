/**
 * @file ifpm_scene.h
 * @brief Scenes: a scalar field on particles evolved by exactly the effects a scene file asks for.
 *
 * A scene file (INI, see doc/scenes.md) names the dimension, the method (sph, fpm, ifpm), the
 * particle layout, the initial field, the effects (diffusion, advection, reaction, source), the
 * boundary condition, the time stepping and the output. The scene solves
 *
 *     du/dt = D lap(u) - v . grad(u) - k u + q(x, y, z, t)
 *
 * keeping only the terms whose key is present in [effects]. Gradients come from one
 * approximator of the chosen method (ifpm_approx.h), built only for advection or a div_grad
 * Laplacian. The Laplacian (scene.laplacian, ifpm_scene_laplacian()) of FPM and IFPM is by
 * default a positive stencil exact for quadratics, that of SPH Brookshaw's; div_grad, the
 * first-order operator applied twice, is available to every method.
 *
 * The pattern: ifpm_scene_load_file() or ifpm_scene_load_string() (parse and check everything,
 * run nothing) -> ifpm_scene_set() to override keys -> ifpm_scene_start() (particles,
 * approximator, initial field; called by the first step if not called before) ->
 * ifpm_scene_step() or ifpm_scene_run() -> read the field, errors and statistics ->
 * ifpm_scene_free().
 *
 * A scene is not thread-safe: use one handle per thread. Errors are reported as everywhere in
 * libifpm (ifpm_errno.h); scene file errors name the file, the line and the key, e.g.
 * "heat.ini:7: [effects] diffusion: 'fast' is not a number".
 */
#ifndef IFPM_SCENE_H
#define IFPM_SCENE_H

#include <stddef.h>
#include <ifpm/ifpm_export.h>

IFPM_BEGIN_DECLS

/** Opaque scene. */
typedef struct ifpm_scene ifpm_scene;

/** The terms of a scene, for ifpm_scene_has_effect(), ifpm_scene_effect_stats() and
 *  ifpm_scene_effect_evaluations(): a field scene's (0 to 4), then a flow's (5 to 9). */
typedef enum {
  IFPM_SCENE_DIFFUSION = 0, /**< du/dt += D lap(u) */
  IFPM_SCENE_ADVECTION = 1, /**< du/dt += -v . grad(u) */
  IFPM_SCENE_REACTION = 2,  /**< du/dt += -k u */
  IFPM_SCENE_SOURCE = 3,    /**< du/dt += q(x, y, z, t) */
  IFPM_SCENE_BOUNDARY = 4,  /**< the Dirichlet or Neumann condition of [boundary] (not a term: imposed on values) */
  IFPM_SCENE_PRESSURE = 5,  /**< flows: dv/dt += -grad(p) / rho, p from the equation of state */
  IFPM_SCENE_VISCOSITY = 6, /**< flows: dv/dt += nu lap(v) */
  IFPM_SCENE_BODY_FORCE = 7, /**< flows: dv/dt += f, a constant acceleration */
  IFPM_SCENE_DENSITY_DIFFUSION = 8, /**< flows: drho/dt += delta h c0 lap(rho) (delta-SPH's diffusive term) */
  IFPM_SCENE_SHIFTING = 9,  /**< flows: particle shifting, a transport velocity down the particles' concentration gradient */
} ifpm_scene_effect;

/** Number of ifpm_scene_effect values. */
enum { IFPM_SCENE_EFFECT_COUNT = 10 };

/** Where a particle lies, for ifpm_scene_get_regions(). */
enum {
  IFPM_SCENE_REGION_INTERIOR = 0,         /**< two spacings or more from every box face */
  IFPM_SCENE_REGION_BOUNDARY = 1,         /**< less than one spacing from a face: a [boundary] condition sets its value */
  IFPM_SCENE_REGION_NEXT_TO_BOUNDARY = 2, /**< the layer inside it, from one to two spacings from a face */
};

/**
 * @brief Load a scene file and check it completely; nothing is run.
 * @param path the INI file. A relative particles.file inside it is relative to the file's directory.
 * @return the scene, or NULL with the reason in ifpm_last_error() (IFPM_EINVAL): unknown
 *         sections or keys, malformed numbers or expressions and missing keys name the file,
 *         the line and the key.
 */
IFPM_API ifpm_scene *ifpm_scene_load_file(const char *path);

/**
 * @brief Load a scene from INI text; otherwise as ifpm_scene_load_file().
 * @param text the INI text
 * @param name the name used in error messages (NULL: "<string>"); a relative particles.file is
 *        relative to the current directory
 * @return as ifpm_scene_load_file()
 */
IFPM_API ifpm_scene *ifpm_scene_load_string(const char *text, const char *name);

/** @brief Free a scene, closing its output files; NULL is a no-op. */
IFPM_API void ifpm_scene_free(ifpm_scene *s);

/**
 * @brief Override one key before the scene starts, as if the file had said it.
 *
 * The whole scene is checked again; if the new value is refused the scene is left as it was.
 * @param s the scene
 * @param key "section.key", e.g. "effects.diffusion" or "scene.method"
 * @param value the value as it would be written in the file, e.g. "0.5". An empty string
 *        removes the key (e.g. an effect), which is refused for a required key.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL, an unknown key or a refused value (the message
 *         names the key); IFPM_ESTATE after ifpm_scene_start().
 */
IFPM_API int ifpm_scene_set(ifpm_scene *s, const char *key, const char *value);

/**
 * @brief Override several keys at once: all are applied, then the scene is checked once.
 *
 * Use it when the keys only make sense together (e.g. "particles.layout" = "random" with
 * "particles.n" = "1024"); one ifpm_scene_set() at a time would refuse the first.
 * @param s the scene
 * @param count number of keys
 * @param keys count "section.key" strings
 * @param values count values, as for ifpm_scene_set(); a later duplicate key wins
 * @return as ifpm_scene_set(); on failure the scene is left as it was.
 */
IFPM_API int ifpm_scene_set_many(ifpm_scene *s, size_t count, const char *const *keys, const char *const *values);

/**
 * @brief The value of a key as the scene uses it (defaults included), e.g. "fpm" for "scene.method".
 * @return a string owned by the scene, valid until the next ifpm_scene_set() or ifpm_scene_free();
 *         NULL if s or key is NULL, the key is unknown, or it is optional and not given.
 */
IFPM_API const char *ifpm_scene_get(const ifpm_scene *s, const char *key);

/**
 * @brief Build the particles, the operators the effects need and the initial field (t = 0).
 *
 * Only what the effects present need is built: no approximator without advection or a
 * div_grad Laplacian, no Laplacian stencil without diffusion (ifpm_scene_operation_counts()).
 * Called by ifpm_scene_step() and ifpm_scene_run() if not called before; calling
 * it again is a no-op.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s or a particle set the method refuses;
 *         IFPM_EDOM if the initial field or the boundary value is NaN or Inf at a particle;
 *         IFPM_ENOMEM. The scene stays unstarted on failure.
 */
IFPM_API int ifpm_scene_start(ifpm_scene *s);

/**
 * @brief Advance one time step dt with the scene's integrator (starting the scene if needed).
 *
 * The new field is computed aside and replaces the old one only once it is finite: a step that
 * fails leaves the field, the time, the steps taken and the statistics as they were, so that
 * calling it again fails the same way.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s; the failures of ifpm_scene_start(); IFPM_EDOM
 *         if the field became NaN or Inf (the step is too large for the method, or the method is
 *         unstable for this scene) or the source is NaN or Inf at a particle.
 */
IFPM_API int ifpm_scene_step(ifpm_scene *s);

/**
 * @brief Progress callback of ifpm_scene_run(), called after every step.
 * @param step steps taken so far
 * @param total_steps steps to t_end
 * @param t the time reached
 * @param user the pointer given to ifpm_scene_run()
 */
typedef void ifpm_scene_progress_t(size_t step, size_t total_steps, double t, void *user);

/**
 * @brief Step until t_end, writing the files of [output] (vtk, csv) at step 0 if starting
 *        from it, every output.every steps and at the last step.
 * @param s the scene
 * @param progress called after every step (may be NULL)
 * @param user passed to progress
 * @return IFPM_SUCCESS, or the first failure of ifpm_scene_step() or ifpm_scene_write_output();
 *         after a failed step the scene and its files are as the last good step left them.
 *         Also IFPM_SUCCESS when the progress callback called ifpm_scene_stop(): then
 *         ifpm_scene_time() is below t_end, and a later ifpm_scene_run() goes on from there.
 */
IFPM_API int ifpm_scene_run(ifpm_scene *s, ifpm_scene_progress_t *progress, void *user);

/**
 * @brief Ask a running ifpm_scene_run() to return after the current step (call it from the
 *        progress callback, e.g. when the user interrupts): that step's output is written,
 *        whatever output.every says. A request made outside a run is forgotten when the next
 *        run begins.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s.
 */
IFPM_API int ifpm_scene_stop(ifpm_scene *s);

/**
 * @brief Write the current state to the files of [output]: a .vtp frame (and the .pvd index)
 *        if output.vtk is given, a CSV row if output.csv is given (the header first).
 *
 * Missing directories are created. Does nothing if [output] names no file.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s or a file that cannot be written (the message
 *         names it); IFPM_ESTATE before the scene started.
 */
IFPM_API int ifpm_scene_write_output(ifpm_scene *s);

/** @brief 1 once the scene has started, else 0. */
IFPM_API int ifpm_scene_started(const ifpm_scene *s);

/** @brief Dimension of the scene (0 if s is NULL). */
IFPM_API size_t ifpm_scene_dim(const ifpm_scene *s);

/** @brief Number of particles (0 if s is NULL or not started). */
IFPM_API size_t ifpm_scene_size(const ifpm_scene *s);

/** @brief The time reached (0 before the first step or if s is NULL). */
IFPM_API double ifpm_scene_time(const ifpm_scene *s);

/** @brief The time step: time.dt, or the stable step of time.dt = auto, shortened so that equal steps reach t_end (0 if not started). */
IFPM_API double ifpm_scene_dt(const ifpm_scene *s);

/** @brief Steps taken so far (0 if s is NULL). */
IFPM_API size_t ifpm_scene_steps_taken(const ifpm_scene *s);

/** @brief Steps from 0 to t_end (0 if not started). */
IFPM_API size_t ifpm_scene_total_steps(const ifpm_scene *s);

/**
 * @brief Copy the field.
 * @param s a started scene
 * @param u output, n values in particle order
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL or a flow (which has velocity, pressure and
 *         density instead); IFPM_ESTATE before start.
 */
IFPM_API int ifpm_scene_get_field(const ifpm_scene *s, double *u);

/**
 * @brief Copy the positions.
 * @param s a started scene
 * @param x output, n*dim coordinates, point-major
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_ESTATE before start.
 */
IFPM_API int ifpm_scene_get_positions(const ifpm_scene *s, double *x);

/**
 * @brief Copy a flow's velocities.
 * @param s a started flow (a scene with a [flow] section)
 * @param v output, n*dim values, particle-major: v[i*dim + d]
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL or a scene that is not a flow; IFPM_ESTATE before start.
 */
IFPM_API int ifpm_scene_get_velocity(const ifpm_scene *s, double *v);

/**
 * @brief Copy a flow's pressures, from its equation of state ([effects] pressure; 0 without one).
 * @param s a started flow
 * @param p output, n values
 * @return as ifpm_scene_get_velocity().
 */
IFPM_API int ifpm_scene_get_pressure(const ifpm_scene *s, double *p);

/**
 * @brief Copy a flow's densities.
 * @param s a started flow
 * @param rho output, n values
 * @return as ifpm_scene_get_velocity().
 */
IFPM_API int ifpm_scene_get_density(const ifpm_scene *s, double *rho);

/**
 * @brief A flow's errors against its [exact] expressions at the current time, as PySPH defines
 *        them (doc/scenes.md): l1_velocity = mean | |v| - |v_e| | / mean |v_e|, linf_velocity =
 *        | max |v| - max |v_e| | / max |v_e|, l1_pressure = mean |(p - mean p) - (p_e - mean p_e)|
 *        / max |p_e|, at the moved particles (absolute where the exact values are 0); the CSV's
 *        columns of the same names.
 * @param s a started flow
 * @param l1_velocity output (may be NULL; needs [exact] u, v, w)
 * @param linf_velocity output (may be NULL; needs [exact] u, v, w)
 * @param l1_pressure output (may be NULL; needs [exact] p)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s, a scene that is not a flow, or an output asked
 *         for whose [exact] expressions the flow lacks (nothing is written then); IFPM_ESTATE
 *         before start; IFPM_EDOM if an expression is NaN or Inf at a particle.
 */
IFPM_API int ifpm_scene_flow_errors(ifpm_scene *s, double *l1_velocity, double *linf_velocity, double *l1_pressure);

/**
 * @brief Copy each particle's region (IFPM_SCENE_REGION_*).
 * @param s a started scene
 * @param region output, n values
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL; IFPM_ESTATE before start.
 */
IFPM_API int ifpm_scene_get_regions(const ifpm_scene *s, unsigned *region);

/**
 * @brief The right-hand side du/dt of the current field at the current time.
 *
 * The sum of the effects present; 0 at particles whose value [boundary] sets. Counts in the
 * statistics like one stage of a step.
 * @param s a started scene
 * @param dudt output, n values
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL or a flow; IFPM_ESTATE before start; IFPM_EDOM
 *         if the source is NaN or Inf at a particle.
 */
IFPM_API int ifpm_scene_rhs(ifpm_scene *s, double *dudt);

/** @brief 1 if the scene has effect (an ifpm_scene_effect; for IFPM_SCENE_BOUNDARY: a [boundary] condition), else 0. */
IFPM_API int ifpm_scene_has_effect(const ifpm_scene *s, int effect);

/** @brief Name of effect (an ifpm_scene_effect): "diffusion", "advection", "reaction", "source", "boundary", "pressure", "viscosity", "body_force", "density_diffusion", "shifting"; NULL if unknown. */
IFPM_API const char *ifpm_scene_effect_name(int effect);

/**
 * @brief Work done for one effect since the scene started.
 *
 * A gradient application is one application of the first-order operator to a whole field
 * (one ifpm_approx_apply() with a gradient output); a Laplacian application is one Laplacian
 * of a whole field. A div_grad Laplacian costs 1 + dim gradient applications, counted too;
 * the positive-stencil and Brookshaw Laplacians cost none (see ifpm_scene_laplacian()).
 * @param s the scene
 * @param effect an ifpm_scene_effect (an int, so that any value a caller passes can be checked)
 * @param gradient_applications output (may be NULL)
 * @param laplacian_applications output (may be NULL)
 * @param seconds output (may be NULL): wall-clock time spent evaluating the effect
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s or an unknown effect.
 */
IFPM_API int ifpm_scene_effect_stats(const ifpm_scene *s, int effect, size_t *gradient_applications, size_t *laplacian_applications, double *seconds);

/**
 * @brief How many times an effect was evaluated since the scene started: once per stage for a
 *        term (every rhs of a field scene, every stage of a flow), once per imposition for the
 *        boundary; 0 for an effect the scene does not have. A failed step counts nothing.
 * @param s the scene
 * @param effect an ifpm_scene_effect
 * @param evaluations output
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s or evaluations, or an unknown effect.
 */
IFPM_API int ifpm_scene_effect_evaluations(const ifpm_scene *s, int effect, size_t *evaluations);

/**
 * @brief How diffusion's Laplacian is formed: "positive" (a positive stencil exact for
 * quadratics, and for cubics where the neighbours allow; the default of FPM and IFPM),
 * "brookshaw" (SPH's; its default) or "div_grad" (the first-order operator applied twice),
 * as scene.laplacian chose; "" for a scene without diffusion, NULL if s is NULL.
 */
IFPM_API const char *ifpm_scene_laplacian(const ifpm_scene *s);

/**
 * @brief Particles whose positive-stencil Laplacian is not exact for quadratics, because no
 * positive stencil among their candidates is (their neighbours all lie on one side, or in a
 * disc through them): their weights are the positive ones closest to it. 0 before
 * ifpm_scene_start(), for other Laplacians, and if s is NULL.
 */
IFPM_API size_t ifpm_scene_laplacian_inconsistent(const ifpm_scene *s);

/**
 * @brief The work a scene has done since it started, counted exactly: what the effects present
 * cost, independent of the machine and its load (ifpm_scene_operation_counts()).
 *
 * A whole-field operation applies to every particle's value at once. Counts only grow; a step
 * or ifpm_scene_rhs() that fails leaves them as they were. Per step, with s stages (euler 1,
 * rk2 2, rk4 4): s right-hand sides, each one gradient application with advection, one
 * Laplacian application with diffusion (and 1 + dim gradient applications with div_grad), one
 * source evaluation with a source; s boundary impositions with a [boundary] condition.
 */
typedef struct {
  /** ifpm_approx_init() calls: 1 if advection or a div_grad Laplacian needs a gradient, else 0 */
  size_t approximator_builds;
  /** pair-form Laplacians built (positive or brookshaw stencils): 1 with diffusion unless div_grad, else 0 */
  size_t laplacian_stencil_builds;
  /** right-hand sides du/dt of a whole field: one per integrator stage, one per ifpm_scene_rhs() */
  size_t rhs_evaluations;
  /** ifpm_approx_apply() calls, each the gradient of a whole field: advection's and div_grad's */
  size_t gradient_applications;
  /** Laplacians of a whole field, of either form */
  size_t laplacian_applications;
  /** of them, applications of the pair-form stencils (the others are div_grad's) */
  size_t stencil_applications;
  /** evaluations of [effects] source at every particle */
  size_t source_evaluations;
  /** impositions of [boundary] on the band: once at the start, after each intermediate stage and at the end of each step */
  size_t boundary_impositions;
} ifpm_scene_counts;

/**
 * @brief Copy the scene's operation counts (all 0 before ifpm_scene_start()).
 *
 * One struct rather than a getter per count: the counts of one moment come together, by name,
 * in C, Fortran (type(ifpm_scene_counts), bind(C)) and Python (a ctypes.Structure) alike. Its
 * size is part of the ABI: a count added later comes with a new function.
 * @param s the scene
 * @param counts output
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s or counts.
 */
IFPM_API int ifpm_scene_operation_counts(const ifpm_scene *s, ifpm_scene_counts *counts);

/** @brief Wall-clock seconds spent in ifpm_scene_step() so far, output excluded (0 if s is NULL). */
IFPM_API double ifpm_scene_step_seconds(const ifpm_scene *s);

/** @brief Wall-clock seconds ifpm_scene_start() took: particles, neighbour search, plans (0 if not started). */
IFPM_API double ifpm_scene_setup_seconds(const ifpm_scene *s);

/**
 * @brief The collective operations of processes that run one scene together, each its part of
 *        the derivatives' rows (ifpm_scene_set_distribution()).
 *
 * The scene holds no communicator itself (libifpm has no MPI dependency): libifpm_mpi's
 * ifpm_mpi_scene_distribute() fills this over an MPI communicator. C only: Fortran and Python
 * call ifpm_mpi_scene_distribute_fcomm() (module ifpm_mpi) instead of building one.
 */
typedef struct {
  /** this process, 0 to size - 1 */
  size_t rank;
  /** processes that run the scene, >= 1 */
  size_t size;
  /** every process passes counts[rank] doubles in block; all receive every process's block,
   *  rank 0's first, in all (sum of counts doubles). Returns IFPM_SUCCESS or an error code */
  int (*allgather)(void *user, const double *block, const size_t *counts, double *all);
  /** every process passes its status and, when it is not IFPM_SUCCESS, its message (a
   *  NUL-terminated string of at most capacity bytes); all return the status of the lowest
   *  rank that failed, its message copied into message (IFPM_SUCCESS if none failed) */
  int (*agree)(void *user, int status, char *message, size_t capacity);
  /** passed to the callbacks */
  void *user;
  /** called with user when the scene is freed or another distribution is set (may be NULL) */
  void (*free_user)(void *user);
} ifpm_scene_distribution;

/**
 * @brief Run the scene's derivatives distributed over the processes of d (before it starts).
 *
 * Every process loads the same scene and calls this with its own rank. Particles, field,
 * sources, boundary and time stepping stay replicated (each process holds all n particles:
 * O(n) memory per process); each process plans and applies the gradient and Laplacian rows of
 * its block of the particles only, and d->allgather gives every process the whole derivative.
 * ifpm_scene_start(), ifpm_scene_step(), ifpm_scene_run(), ifpm_scene_rhs() and
 * ifpm_scene_write_output() are then collective: call them in the same order on every process.
 * Their errors are agreed over the processes (d->agree): all fail alike with the same message;
 * a stop request (ifpm_scene_stop()) on any process ends the run at the same step on all.
 * Only rank 0 writes the files of [output]. Results equal those of one process to rounding
 * (1e-13 relative per step; IFPM's bit for bit).
 * @param s the scene, not started
 * @param d the operations, copied; NULL runs on this process alone again (as does size 1,
 *        whose callbacks are not called)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s, size 0, rank >= size or, with size > 1, a NULL
 *         allgather or agree;
 *         IFPM_ESTATE after ifpm_scene_start(). On failure d->free_user is not called.
 */
IFPM_API int ifpm_scene_set_distribution(ifpm_scene *s, const ifpm_scene_distribution *d);

/**
 * @brief Bytes this process received from the others in the distribution's allgathers.
 *
 * The payload only (8 bytes a value; MPI's own headers are not counted); 0 on one process.
 * @param s the scene
 * @param setup_bytes output (may be NULL): during ifpm_scene_start() (the Laplacian's diagonal and flags)
 * @param step_bytes output (may be NULL): during the steps and ifpm_scene_rhs() so far (a failed
 *        step counts nothing, as for the other statistics)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL s.
 */
IFPM_API int ifpm_scene_exchanged_bytes(const ifpm_scene *s, size_t *setup_bytes, size_t *step_bytes);

/** @brief 1 if the scene gives an exact solution (output.exact), else 0. */
IFPM_API int ifpm_scene_has_exact(const ifpm_scene *s);

/**
 * @brief The exact solution output.exact at the particles at the current time.
 * @param s a started scene with an exact solution
 * @param u_exact output, n values
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL or a scene without output.exact; IFPM_ESTATE
 *         before start; IFPM_EDOM if the expression is NaN or Inf at a particle.
 */
IFPM_API int ifpm_scene_get_exact(ifpm_scene *s, double *u_exact);

/**
 * @brief Errors of the field against output.exact at the current time, relative to max |exact|.
 *
 * l2 = sqrt(mean (u - exact)^2) / max |exact|, linf = max |u - exact| / max |exact| over all
 * particles; boundary_linf is linf over the IFPM_SCENE_REGION_NEXT_TO_BOUNDARY particles
 * (0 if there are none). Where max |exact| is 0 the errors are absolute.
 * @param s a started scene with an exact solution
 * @param l2 output (may be NULL)
 * @param linf output (may be NULL)
 * @param boundary_linf output (may be NULL)
 * @return as ifpm_scene_get_exact().
 */
IFPM_API int ifpm_scene_errors(ifpm_scene *s, double *l2, double *linf, double *boundary_linf);

IFPM_END_DECLS

#endif /* IFPM_SCENE_H */
