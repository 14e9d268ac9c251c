/* Scenes: the engine simulates only what the scene calls for (exact operation counts; the time
 * per step is measured by examples/scene_effects, doc/benchmarks.md), a failed step changes nothing,
 * the shipped scenes meet their measured errors, the operators converge at the orders
 * doc/scenes.md states, malformed scenes are refused with file, line and key, overrides work.
 *
 * Every error bound below is at most about twice the value measured when the bound was set
 * (release build, gcc 12, x86-64); the measured value is written next to it. */
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <pthread.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_scene.h>

static const double pi = 3.14159265358979323846;

#ifndef IFPM_SCENES_DIR
#error "IFPM_SCENES_DIR must name examples/scenes"
#endif

/* cmocka 1.1.5 has no assert_double_equal. */
#define IFPM_ASSERT_NEAR(a, b, tol) assert_near_impl((a), (b), (tol), #a, __FILE__, __LINE__)
#define ASSERT_BELOW(value, bound) assert_below_impl((value), (bound), #value, __FILE__, __LINE__)
#define ASSERT_ABOVE(value, bound) assert_above_impl((value), (bound), #value, __FILE__, __LINE__)
#define ASSERT_OK(call) assert_ok_impl((call), #call, __FILE__, __LINE__)

static void assert_near_impl(double a, double b, double tol, const char *what, const char *file, int line) {
  if (!(fabs(a - b) <= tol)) {
    print_error("%s = %.17g, expected %.17g within %.3g\n", what, a, b, tol);
    _fail(file, line);
  }
}

static void assert_below_impl(double value, double bound, const char *what, const char *file, int line) {
  if (!(value < bound)) {
    print_error("%s = %.6g, must be below %.6g\n", what, value, bound);
    _fail(file, line);
  }
}

static void assert_above_impl(double value, double bound, const char *what, const char *file, int line) {
  if (!(value > bound)) {
    print_error("%s = %.6g, must be above %.6g\n", what, value, bound);
    _fail(file, line);
  }
}

static void assert_ok_impl(int status, const char *what, const char *file, int line) {
  if (status != IFPM_SUCCESS) {
    print_error("%s returned %d: %s\n", what, status, ifpm_last_error());
    _fail(file, line);
  }
}

/* ---- helpers ---------------------------------------------------------------------------- */

/* A shipped scene with its output files switched off, plus (key, value) overrides ending in NULL. */
static ifpm_scene *shipped(const char *name, ...) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s", IFPM_SCENES_DIR, name);
  ifpm_scene *scene = ifpm_scene_load_file(path);
  if (!scene) fail_msg("loading %s: %s", path, ifpm_last_error());
  const char *keys[16] = {"output.vtk", "output.csv"}, *values[16] = {"", ""};
  size_t count = 2;
  va_list args;
  va_start(args, name);
  for (const char *key; count < 16 && (key = va_arg(args, const char *)) != NULL; ++count) {
    keys[count] = key;
    values[count] = va_arg(args, const char *);
  }
  va_end(args);
  ASSERT_OK(ifpm_scene_set_many(scene, count, keys, values));
  return scene;
}

struct errors {
  double l2, linf, next_to_boundary;
};

static struct errors run_to_end(ifpm_scene *scene) {
  struct errors e;
  ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
  ASSERT_OK(ifpm_scene_errors(scene, &e.l2, &e.linf, &e.next_to_boundary));
  return e;
}

static size_t gradients(const ifpm_scene *scene, int effect) {
  size_t count = 0;
  ASSERT_OK(ifpm_scene_effect_stats(scene, effect, &count, NULL, NULL));
  return count;
}

static size_t laplacians(const ifpm_scene *scene, int effect) {
  size_t count = 0;
  ASSERT_OK(ifpm_scene_effect_stats(scene, effect, NULL, &count, NULL));
  return count;
}

static size_t total_gradients(const ifpm_scene *scene) {
  size_t total = 0;
  for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e) total += gradients(scene, e);
  return total;
}

static size_t total_laplacians(const ifpm_scene *scene) {
  size_t total = 0;
  for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e) total += laplacians(scene, e);
  return total;
}

/* A small 2D scene on a 33 x 33 grid with the given [effects] lines. */
static ifpm_scene *grid_scene(const char *method, const char *effects, const char *integrator) {
  char text[1024];
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = %s\n"
           "[particles]\nlayout = grid\nn = 33 33\nlo = 0 0\nhi = 1 1\n"
           "[field]\ninitial = sin(pi*x) * sin(pi*y)\n"
           "[effects]\n%s\n"
           "[time]\nt_end = 0.01\ndt = 0.0001\nintegrator = %s\n",
           method, effects, integrator);
  ifpm_scene *scene = ifpm_scene_load_string(text, "counts.ini");
  if (!scene) fail_msg("%s", ifpm_last_error());
  return scene;
}

static void step_times(ifpm_scene *scene, size_t steps) {
  for (size_t k = 0; k < steps; ++k) ASSERT_OK(ifpm_scene_step(scene));
}

/* ---- only the effects the scene calls for ----------------------------------------------- */

static void advection_only_computes_no_laplacian(void **state) {
  (void)state;
  ifpm_scene *scene = grid_scene("fpm", "advection = 1 0.5", "rk4");
  step_times(scene, 5);
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_DIFFUSION), 0);
  assert_int_equal(total_laplacians(scene), 0);
  assert_int_equal(gradients(scene, IFPM_SCENE_ADVECTION), 5 * 4); /* one per RK4 stage */
  assert_int_equal(total_gradients(scene), 5 * 4);
  double diffusion_seconds = -1;
  ASSERT_OK(ifpm_scene_effect_stats(scene, IFPM_SCENE_DIFFUSION, NULL, NULL, &diffusion_seconds));
  IFPM_ASSERT_NEAR(diffusion_seconds, 0.0, 0.0);
  ifpm_scene_free(scene);
}

static void reaction_and_source_compute_no_derivative(void **state) {
  (void)state;
  ifpm_scene *scene = grid_scene("fpm", "reaction = 2\nsource = x*y*t", "rk2");
  step_times(scene, 7);
  assert_int_equal(total_gradients(scene), 0);
  assert_int_equal(total_laplacians(scene), 0);
  ifpm_scene_counts counts;
  ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
  assert_int_equal(counts.rhs_evaluations, 7 * 2); /* the reaction is evaluated at every stage */
  assert_int_equal(counts.source_evaluations, 7 * 2);
  assert_int_equal(counts.approximator_builds, 0);
  ifpm_scene_free(scene);
}

/* A Laplacian of pair form (positive, brookshaw) applies no gradient; div_grad applies 1 + dim. */
static void laplacian_counts_per_method_and_integrator(void **state) {
  (void)state;
  const struct {
    const char *method, *laplacian, *integrator;
    size_t stages, per_laplacian;
  } cases[] = {{"fpm", "auto", "euler", 1, 0},     {"fpm", "div_grad", "rk2", 2, 1 + 2},
               {"ifpm", "div_grad", "rk4", 4, 1 + 2}, {"ifpm", "positive", "rk4", 4, 0},
               {"sph", "auto", "rk4", 4, 0},       {"sph", "positive", "euler", 1, 0}};
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
    ifpm_scene *scene = grid_scene(cases[c].method, "diffusion = 0.1", cases[c].integrator);
    ASSERT_OK(ifpm_scene_set(scene, "scene.laplacian", cases[c].laplacian));
    step_times(scene, 3);
    const size_t laplacian_count = 3 * cases[c].stages;
    const size_t per_laplacian = cases[c].per_laplacian;
    const char *expected = strcmp(cases[c].laplacian, "auto") != 0 ? cases[c].laplacian
                           : strcmp(cases[c].method, "sph") == 0   ? "brookshaw"
                                                                   : "positive";
    assert_string_equal(ifpm_scene_laplacian(scene), expected);
    assert_int_equal(laplacians(scene, IFPM_SCENE_DIFFUSION), laplacian_count);
    assert_int_equal(gradients(scene, IFPM_SCENE_DIFFUSION), laplacian_count * per_laplacian);
    assert_int_equal(gradients(scene, IFPM_SCENE_ADVECTION), 0);
    ifpm_scene_free(scene);
  }
}

/* Compares every count, naming the first that differs. */
static void assert_counts_equal(const ifpm_scene_counts *got, const ifpm_scene_counts *expected, const char *label) {
  const struct {
    const char *name;
    size_t got, expected;
  } fields[] = {
      {"approximator_builds", got->approximator_builds, expected->approximator_builds},
      {"laplacian_stencil_builds", got->laplacian_stencil_builds, expected->laplacian_stencil_builds},
      {"rhs_evaluations", got->rhs_evaluations, expected->rhs_evaluations},
      {"gradient_applications", got->gradient_applications, expected->gradient_applications},
      {"laplacian_applications", got->laplacian_applications, expected->laplacian_applications},
      {"stencil_applications", got->stencil_applications, expected->stencil_applications},
      {"source_evaluations", got->source_evaluations, expected->source_evaluations},
      {"boundary_impositions", got->boundary_impositions, expected->boundary_impositions},
  };
  for (size_t f = 0; f < sizeof fields / sizeof fields[0]; ++f)
    if (fields[f].got != fields[f].expected)
      fail_msg("%s: %s = %zu, expected %zu", label, fields[f].name, fields[f].got, fields[f].expected);
}

/* What each effect set costs, counted exactly over 5 steps of a 33 x 33 grid (s stages per
 * step: euler 1, rk2 2, rk4 4): diffusion and advection take a Laplacian and a gradient per
 * stage; advection alone builds no Laplacian stencil and applies none; reaction and source
 * build and apply no operator at all (README: "a scene without diffusion never computes a
 * Laplacian, one with only reaction and source computes no derivative"). A positive-stencil
 * Laplacian alone needs no approximator; div_grad needs no stencil and applies 1 + dim
 * gradients per Laplacian. A [boundary] condition is imposed once at the start and once per
 * stage. The time per step of these sets is measured in doc/benchmarks.md. */
static void operation_counts_follow_the_effects(void **state) {
  (void)state;
  const size_t steps = 5;
  const struct {
    const char *method, *laplacian, *effects, *integrator;
    ifpm_scene_counts per_step;   /* rhs_evaluations ... boundary_impositions for one step */
    size_t approximators, stencils; /* built once, at the start */
  } cases[] = {
      {"fpm", "auto", "diffusion = 0.1\nadvection = 1 0.5", "rk4", {0, 0, 4, 4, 4, 4, 0, 0}, 1, 1},
      {"fpm", "auto", "advection = 1 0.5", "euler", {0, 0, 1, 1, 0, 0, 0, 0}, 1, 0},
      {"ifpm", "auto", "advection = 1 0.5", "rk2", {0, 0, 2, 2, 0, 0, 0, 0}, 1, 0},
      {"fpm", "auto", "reaction = 2", "rk4", {0, 0, 4, 0, 0, 0, 0, 0}, 0, 0},
      {"sph", "auto", "reaction = 2\nsource = x*y*t", "rk2", {0, 0, 2, 0, 0, 0, 2, 0}, 0, 0},
      {"fpm", "auto", "diffusion = 0.1", "euler", {0, 0, 1, 0, 1, 1, 0, 0}, 0, 1},
      {"sph", "auto", "diffusion = 0.1\nsource = 1", "rk4", {0, 0, 4, 0, 4, 4, 4, 0}, 0, 1},
      {"fpm", "div_grad", "diffusion = 0.1", "rk2", {0, 0, 2, 2 * (1 + 2), 2, 0, 0, 0}, 1, 0},
      {"ifpm", "div_grad", "diffusion = 0.1\nadvection = 1 0", "euler", {0, 0, 1, 1 + (1 + 2), 1, 0, 0, 0}, 1, 0},
      {"fpm", "auto", "diffusion = 0.1\n[boundary]\ndirichlet = 0", "rk4", {0, 0, 4, 0, 4, 4, 0, 4}, 0, 1},
      {"ifpm", "auto", "advection = 1 0\n[boundary]\nneumann = 0", "euler", {0, 0, 1, 1, 0, 0, 0, 1}, 1, 0},
  };
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
    char label[160];
    snprintf(label, sizeof label, "%s, laplacian %s, %s, [effects] %s", cases[c].method, cases[c].laplacian,
             cases[c].integrator, cases[c].effects);
    ifpm_scene *scene = grid_scene(cases[c].method, cases[c].effects, cases[c].integrator);
    if (strcmp(cases[c].laplacian, "auto") != 0)
      ASSERT_OK(ifpm_scene_set(scene, "scene.laplacian", cases[c].laplacian));
    ifpm_scene_counts counts, expected = {0};
    memset(&counts, 0xff, sizeof counts);
    ASSERT_OK(ifpm_scene_operation_counts(scene, &counts)); /* before the start: nothing done */
    assert_counts_equal(&counts, &expected, label);

    const int has_boundary = ifpm_scene_has_effect(scene, IFPM_SCENE_BOUNDARY);
    ASSERT_OK(ifpm_scene_start(scene));
    expected.approximator_builds = cases[c].approximators;
    expected.laplacian_stencil_builds = cases[c].stencils;
    expected.boundary_impositions = has_boundary ? 1 : 0; /* the initial field's */
    ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
    assert_counts_equal(&counts, &expected, label);

    step_times(scene, steps);
    const ifpm_scene_counts *per_step = &cases[c].per_step;
    expected.rhs_evaluations = steps * per_step->rhs_evaluations;
    expected.gradient_applications = steps * per_step->gradient_applications;
    expected.laplacian_applications = steps * per_step->laplacian_applications;
    expected.stencil_applications = steps * per_step->stencil_applications;
    expected.source_evaluations = steps * per_step->source_evaluations;
    expected.boundary_impositions += steps * per_step->boundary_impositions;
    ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
    assert_counts_equal(&counts, &expected, label);
    /* the per-effect statistics add up to the same totals */
    assert_int_equal(total_gradients(scene), expected.gradient_applications);
    assert_int_equal(total_laplacians(scene), expected.laplacian_applications);

    /* ifpm_scene_rhs() counts like one stage; ifpm_scene_run() like its steps */
    double *dudt = malloc(ifpm_scene_size(scene) * sizeof *dudt);
    assert_non_null(dudt);
    ASSERT_OK(ifpm_scene_rhs(scene, dudt));
    free(dudt);
    ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
    assert_int_equal(counts.rhs_evaluations, expected.rhs_evaluations + 1);
    const size_t laplacians_per_rhs = per_step->laplacian_applications > 0 ? 1 : 0;
    assert_int_equal(counts.laplacian_applications, expected.laplacian_applications + laplacians_per_rhs);
    assert_int_equal(counts.boundary_impositions, expected.boundary_impositions); /* rhs imposes nothing */
    ifpm_scene_free(scene);
  }

  ifpm_scene_counts counts;
  ifpm_scene *scene = grid_scene("fpm", "reaction = 1", "euler");
  assert_int_equal(ifpm_scene_operation_counts(NULL, &counts), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_operation_counts(scene, NULL), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "ifpm_scene_operation_counts"));
  ifpm_scene_free(scene);
}

/* ---- the shipped scenes ----------------------------------------------------------------- */

/* heat2d.ini run to its end with a method and n x n particles; each combination runs once. */
static struct errors heat2d(const char *method, int n) {
  static struct {
    const char *method;
    int n;
    struct errors errors;
  } done[8];
  static size_t done_count;
  for (size_t k = 0; k < done_count; ++k)
    if (strcmp(done[k].method, method) == 0 && done[k].n == n) return done[k].errors;
  char counts[32];
  snprintf(counts, sizeof counts, "%d %d", n, n);
  ifpm_scene *scene = shipped("heat2d.ini", "scene.method", method, "particles.n", counts, NULL);
  const struct errors e = run_to_end(scene);
  IFPM_ASSERT_NEAR(ifpm_scene_time(scene), 0.05, 1e-15);
  ifpm_scene_free(scene);
  assert_true(done_count < 8);
  done[done_count].method = method, done[done_count].n = n, done[done_count].errors = e;
  ++done_count;
  return e;
}

static void shipped_heat2d_fpm_error(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("heat2d.ini", NULL);
  assert_string_equal(ifpm_scene_get(scene, "scene.method"), "fpm");
  assert_string_equal(ifpm_scene_get(scene, "particles.n"), "33 33");
  ifpm_scene_free(scene);
  const struct errors e = heat2d("fpm", 33);
  ASSERT_BELOW(e.l2, 2.8e-3);               /* measured 1.365e-3 */
  ASSERT_BELOW(e.linf, 5.7e-3);             /* measured 2.816e-3 */
  ASSERT_BELOW(e.next_to_boundary, 5.6e-4); /* measured 2.755e-4 */
}

/* FPM and IFPM beat SPH next to the boundary: measured 2.75e-4 (FPM) and 6.70e-4 (IFPM)
 * against 7.30e-3, 26x and 10.9x. Both use the positive-stencil Laplacian. */
static void shipped_heat2d_methods_compared(void **state) {
  (void)state;
  const struct errors e_sph = heat2d("sph", 33), e_fpm = heat2d("fpm", 33), e_ifpm = heat2d("ifpm", 33);
  ASSERT_BELOW(e_sph.l2, 1.9e-2);                 /* measured 9.424e-3 */
  ASSERT_BELOW(e_sph.next_to_boundary, 1.5e-2);   /* measured 7.297e-3 */
  ASSERT_BELOW(e_ifpm.l2, 6.7e-3);                /* measured 3.332e-3 */
  ASSERT_BELOW(e_ifpm.next_to_boundary, 1.4e-3);  /* measured 6.702e-4 */
  ASSERT_BELOW(10 * e_fpm.next_to_boundary, e_sph.next_to_boundary);
  ASSERT_BELOW(4 * e_ifpm.next_to_boundary, e_sph.next_to_boundary);
  ASSERT_BELOW(e_fpm.l2, e_sph.l2);
  ASSERT_BELOW(e_ifpm.l2, e_sph.l2);
}

static void shipped_advection1d_error(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("advection1d.ini", NULL);
  const struct errors e = run_to_end(scene);
  ASSERT_BELOW(e.l2, 8.4e-3);   /* measured 4.197e-3 */
  ASSERT_BELOW(e.linf, 4.4e-2); /* measured 2.228e-2 */
  assert_int_equal(total_laplacians(scene), 0);
  assert_int_equal(total_gradients(scene), 4 * ifpm_scene_total_steps(scene));
  ifpm_scene_free(scene);

  scene = shipped("advection1d.ini", "scene.method", "ifpm", NULL);
  const struct errors e_ifpm = run_to_end(scene);
  ASSERT_BELOW(e_ifpm.l2, 5.8e-3); /* measured 2.893e-3: central differences on the grid */
  ifpm_scene_free(scene);
}

static void shipped_reaction_diffusion2d_error(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("reaction_diffusion2d.ini", NULL);
  const struct errors e = run_to_end(scene);
  ASSERT_BELOW(e.l2, 1.1e-3);               /* measured 5.556e-4 */
  ASSERT_BELOW(e.linf, 2.3e-3);             /* measured 1.146e-3 */
  ASSERT_BELOW(e.next_to_boundary, 2.3e-4); /* measured 1.120e-4 */
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_ADVECTION), 0);
  assert_int_equal(gradients(scene, IFPM_SCENE_ADVECTION), 0);
  for (int effect = IFPM_SCENE_REACTION; effect <= IFPM_SCENE_BOUNDARY; ++effect)
    assert_int_equal(ifpm_scene_has_effect(scene, effect), 1);
  ifpm_scene_free(scene);
}

/* Random particles: FPM l2 3.75e-3, IFPM 3.09e-3, SPH 0.187 (its Brookshaw sums are
 * inconsistent on disordered particles). */
static void shipped_heat2d_random_error(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("heat2d_random.ini", NULL);
  const struct errors e = run_to_end(scene);
  ASSERT_BELOW(e.l2, 7.5e-3);   /* measured 3.747e-3 */
  ASSERT_BELOW(e.linf, 4.6e-2); /* measured 2.291e-2 */
  assert_int_equal(ifpm_scene_laplacian_inconsistent(scene), 0);
  ifpm_scene_free(scene);
  scene = shipped("heat2d_random.ini", "scene.method", "ifpm", NULL);
  const struct errors e_ifpm = run_to_end(scene);
  ASSERT_BELOW(e_ifpm.l2, 6.2e-3); /* measured 3.086e-3 */
  ifpm_scene_free(scene);
  scene = shipped("heat2d_random.ini", "scene.method", "sph", NULL);
  const struct errors e_sph = run_to_end(scene);
  ASSERT_BELOW(10 * e.l2, e_sph.l2);
  ASSERT_BELOW(10 * e_ifpm.l2, e_sph.l2);
  ifpm_scene_free(scene);
}

/* The hard case for a Laplacian: random particles with a small kernel (h = 1.2 spacings, ~18
 * neighbours). With explicit Euler at dt = auto the positive stencils keep every value a convex
 * combination of old ones, so u = sin(pi x) sin(pi y) decaying stays within [0, 1] at every step,
 * for FPM and IFPM; FPM's div(grad) has growing modes there (l2 error 1e34 at t_end). */
static void shipped_random_particles_keep_the_maximum_principle(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_scene *scene = shipped("heat2d_random.ini", "scene.method", methods[m], "scene.h_factor", "1.2",
                                "time.integrator", "euler", "particles.n", "2048", NULL);
    ASSERT_OK(ifpm_scene_start(scene));
    const size_t n = ifpm_scene_size(scene), steps = ifpm_scene_total_steps(scene);
    double *u = malloc(n * sizeof *u);
    assert_non_null(u);
    double lowest = INFINITY, highest = -INFINITY;
    for (size_t step = 0; step < steps; ++step) {
      ASSERT_OK(ifpm_scene_step(scene));
      ASSERT_OK(ifpm_scene_get_field(scene, u));
      for (size_t i = 0; i < n; ++i) lowest = fmin(lowest, u[i]), highest = fmax(highest, u[i]);
    }
    print_message("%s, Euler, %zu steps: u in [%.3g, %.6g], %zu particles without a consistent stencil\n",
                  methods[m], steps, lowest, highest, ifpm_scene_laplacian_inconsistent(scene));
    assert_true(ifpm_scene_laplacian_inconsistent(scene) < 8); /* measured 1 of 2048 */
    ASSERT_ABOVE(lowest, -1e-14);
    ASSERT_BELOW(highest, 1 + 1e-14);
    double l2 = 0;
    ASSERT_OK(ifpm_scene_errors(scene, &l2, NULL, NULL));
    ASSERT_BELOW(l2, 0.05);
    free(u);
    ifpm_scene_free(scene);
  }
  ifpm_scene *scene = shipped("heat2d_random.ini", "scene.h_factor", "1.2", "scene.laplacian", "div_grad",
                              "particles.n", "2048", NULL);
  ASSERT_ABOVE(run_to_end(scene).l2, 1e3); /* measured 1.4e34 */
  ifpm_scene_free(scene);
}

/* Hard particle sets for the positive stencils: a 17 x 17 grid plus 4 copies of its centre,
 * 10 particles within 1e-9 of (0.25, 0.25) and 60 on a segment at y = 0.75 spaced 1e-5 (the 30
 * nearest of those are collinear: their stencils come from the widened sets). Close pairs get
 * small weights, so dt = auto stays t_end/100 and Euler keeps u within [0, 1]. Measured l2:
 * FPM 7.28e-4, IFPM 2.91e-3. */
static void hard_particle_sets_stay_stable(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char csv[600], text[1400];
  snprintf(csv, sizeof csv, "%s/hard.csv", directory);
  FILE *out = fopen(csv, "w");
  assert_non_null(out);
  fprintf(out, "x,y\n");
  for (int i = 0; i <= 16; ++i)
    for (int j = 0; j <= 16; ++j) fprintf(out, "%.17g,%.17g\n", i / 16.0, j / 16.0);
  for (int k = 0; k < 4; ++k) fprintf(out, "0.5,0.5\n");
  for (int k = 0; k < 10; ++k) fprintf(out, "%.17g,%.17g\n", 0.25 + 1e-9 * cos(k), 0.25 + 1e-9 * sin(k));
  for (int k = 0; k < 60; ++k) fprintf(out, "%.17g,0.75\n", 0.5 + 1e-5 * k);
  fclose(out);
  const char *methods[] = {"fpm", "ifpm"};
  const double bound[] = {1.5e-3, 6.3e-3};
  for (int m = 0; m < 2; ++m) {
    snprintf(text, sizeof text,
             "[scene]\ndim = 2\nmethod = %s\n[particles]\nlayout = file\nfile = %s\n"
             "[field]\ninitial = sin(pi*x) * sin(pi*y)\n[effects]\ndiffusion = 1\n[boundary]\ndirichlet = 0\n"
             "[time]\nt_end = 0.01\nintegrator = euler\n[output]\nexact = exp(-2*pi^2*t) * sin(pi*x) * sin(pi*y)\n",
             methods[m], csv);
    ifpm_scene *scene = ifpm_scene_load_string(text, "hard.ini");
    if (!scene) fail_msg("%s", ifpm_last_error());
    ASSERT_OK(ifpm_scene_start(scene));
    IFPM_ASSERT_NEAR(ifpm_scene_dt(scene), 1e-4, 1e-18);
    assert_int_equal(ifpm_scene_laplacian_inconsistent(scene), 0);
    const size_t n = ifpm_scene_size(scene);
    assert_int_equal(n, 17 * 17 + 4 + 10 + 60);
    double *u = malloc(n * sizeof *u);
    assert_non_null(u);
    double lowest = INFINITY, highest = -INFINITY;
    while (ifpm_scene_steps_taken(scene) < ifpm_scene_total_steps(scene)) {
      ASSERT_OK(ifpm_scene_step(scene));
      ASSERT_OK(ifpm_scene_get_field(scene, u));
      for (size_t i = 0; i < n; ++i) lowest = fmin(lowest, u[i]), highest = fmax(highest, u[i]);
    }
    ASSERT_ABOVE(lowest, -1e-14);
    ASSERT_BELOW(highest, 1 + 1e-14);
    double l2 = 0;
    ASSERT_OK(ifpm_scene_errors(scene, &l2, NULL, NULL));
    print_message("%s on the hard set: l2 %.4g\n", methods[m], l2);
    ASSERT_BELOW(l2, bound[m]);
    free(u);
    ifpm_scene_free(scene);
  }
  remove(csv), rmdir(directory);
}

/* ---- convergence orders ----------------------------------------------------------------- */

/* Max relative error of the scene's du/dt = lap(u) against the exact Laplacian of
 * u = sin(pi x) sin(2 pi y) over the interior particles of an n x n grid. */
static double interior_laplacian_error(const char *method, const char *laplacian, int n) {
  char text[600];
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = %s\nlaplacian = %s\n[particles]\nlayout = grid\nn = %d %d\nlo = 0 0\nhi = 1 1\n"
           "[field]\ninitial = sin(pi*x) * sin(2*pi*y)\n[effects]\ndiffusion = 1\n[time]\nt_end = 1\n",
           method, laplacian, n, n);
  ifpm_scene *scene = ifpm_scene_load_string(text, "order.ini");
  assert_non_null(scene);
  ASSERT_OK(ifpm_scene_start(scene));
  const size_t count = ifpm_scene_size(scene);
  double *x = malloc(2 * count * sizeof *x), *dudt = malloc(count * sizeof *dudt);
  unsigned *region = malloc(count * sizeof *region);
  assert_non_null(x), assert_non_null(dudt), assert_non_null(region);
  ASSERT_OK(ifpm_scene_get_positions(scene, x));
  ASSERT_OK(ifpm_scene_rhs(scene, dudt));
  ASSERT_OK(ifpm_scene_get_regions(scene, region));
  const double scale = 5 * pi * pi; /* max |lap u| */
  double worst = 0;
  for (size_t i = 0; i < count; ++i) {
    if (region[i] != IFPM_SCENE_REGION_INTERIOR) continue;
    const double exact = -scale * sin(pi * x[2 * i]) * sin(2 * pi * x[2 * i + 1]);
    worst = fmax(worst, fabs(dudt[i] - exact) / scale);
  }
  assert_int_equal(laplacians(scene, IFPM_SCENE_DIFFUSION), 1);
  free(x), free(dudt), free(region);
  ifpm_scene_free(scene);
  return worst;
}

/* Interior order of the Laplacian between dx = 1/32 and 1/64: the positive stencils FPM 2.00
 * (7.170e-3 -> 1.798e-3) and IFPM 1.99 (1.736e-2 -> 4.369e-3); FPM div(grad) 1.99 (2.116e-2 ->
 * 5.332e-3); IFPM div(grad) 1.00 (0.1173 -> 0.0588, its one-sided axis); SPH 0.46 (1.449e-2 ->
 * 1.053e-2: Brookshaw with h = 1.2 dx does not converge). */
static void laplacian_orders(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm", "fpm", "ifpm", "sph"};
  const char *laplacians[] = {"auto", "auto", "div_grad", "div_grad", "auto"};
  const double low[] = {1.8, 1.8, 1.8, 0.85, 0.2}, high[] = {2.2, 2.2, 2.2, 1.15, 0.7};
  for (int m = 0; m < 5; ++m) {
    const double coarse = interior_laplacian_error(methods[m], laplacians[m], 33);
    const double fine = interior_laplacian_error(methods[m], laplacians[m], 65);
    const double order = log2(coarse / fine);
    print_message("%s (%s): interior Laplacian error %.4g -> %.4g, order %.2f\n", methods[m], laplacians[m], coarse,
                  fine, order);
    ASSERT_ABOVE(order, low[m]);
    ASSERT_BELOW(order, high[m]);
  }
}

/* heat2d's solution from dx = 1/16 to 1/32: FPM (positive stencils) l2 5.289e-3 -> 1.365e-3,
 * order 1.95; SPH 1.590e-2 -> 9.424e-3, order 0.75. */
static void shipped_heat2d_solution_orders(void **state) {
  (void)state;
  const double fpm_order = log2(heat2d("fpm", 17).l2 / heat2d("fpm", 33).l2);
  const double sph_order = log2(heat2d("sph", 17).l2 / heat2d("sph", 33).l2);
  print_message("heat2d solution order: fpm %.2f, sph %.2f\n", fpm_order, sph_order);
  ASSERT_ABOVE(fpm_order, 1.75);
  ASSERT_BELOW(fpm_order, 2.15);
  ASSERT_ABOVE(sph_order, 0.4);
  ASSERT_BELOW(sph_order, 1.1);
}

/* Zero flux at both ends: u = exp(-pi^2 t) cos(pi x). On a grid the band takes the quadratic
 * along the normal through the next two particles: FPM l2 9.398e-4 (dx = 1/32) -> 2.754e-4
 * (dx = 1/64), order 1.77 (2.451e-3 at dx = 1/16). With div_grad the imposition is the
 * first-order one: 4.197e-2 -> 2.024e-2 (dx = 1/16 -> 1/32), order 1.05. */
static void neumann_orders(void **state) {
  (void)state;
  const char *text =
      "[scene]\ndim = 1\nmethod = fpm\n[particles]\nlayout = grid\nn = 17\nlo = 0\nhi = 1\n"
      "[field]\ninitial = cos(pi*x)\n[effects]\ndiffusion = 1\n[boundary]\nneumann = 0\n"
      "[time]\nt_end = 0.1\n[output]\nexact = exp(-pi^2*t) * cos(pi*x)\n";
  const struct {
    const char *laplacian, *coarse_n, *fine_n;
    double fine_bound, low, high;
  } cases[] = {{"auto", "33", "65", 5.5e-4, 1.5, 2.2}, {"div_grad", "17", "33", 4e-2, 0.85, 1.3}};
  for (int c = 0; c < 2; ++c) {
    ifpm_scene *coarse = ifpm_scene_load_string(text, "neumann.ini");
    ifpm_scene *fine = ifpm_scene_load_string(text, "neumann.ini");
    assert_non_null(coarse), assert_non_null(fine);
    ASSERT_OK(ifpm_scene_set(coarse, "scene.laplacian", cases[c].laplacian));
    ASSERT_OK(ifpm_scene_set(fine, "scene.laplacian", cases[c].laplacian));
    ASSERT_OK(ifpm_scene_set(coarse, "particles.n", cases[c].coarse_n));
    ASSERT_OK(ifpm_scene_set(fine, "particles.n", cases[c].fine_n));
    const double e_coarse = run_to_end(coarse).l2, e_fine = run_to_end(fine).l2;
    const double order = log2(e_coarse / e_fine);
    print_message("neumann, %s: l2 %.4g -> %.4g, order %.2f\n", cases[c].laplacian, e_coarse, e_fine, order);
    ASSERT_BELOW(e_fine, cases[c].fine_bound);
    ASSERT_ABOVE(order, cases[c].low);
    ASSERT_BELOW(order, cases[c].high);
    ifpm_scene_free(coarse), ifpm_scene_free(fine);
  }
}

/* ---- malformed scenes ------------------------------------------------------------------- */

static const char *valid_scene =
    "[scene]\n"                 /* 1 */
    "dim = 2\n"                 /* 2 */
    "method = fpm\n"            /* 3 */
    "[particles]\n"             /* 4 */
    "layout = grid\n"           /* 5 */
    "n = 9 9\n"                 /* 6 */
    "lo = 0 0\n"                /* 7 */
    "hi = 1 1\n"                /* 8 */
    "[field]\n"                 /* 9 */
    "initial = sin(pi*x)\n"     /* 10 */
    "[effects]\n"               /* 11 */
    "diffusion = 1\n"           /* 12 */
    "[time]\n"                  /* 13 */
    "t_end = 0.01\n";           /* 14 */

/* The valid scene with line `line` replaced by `replacement` ("" deletes it, a text ending
 * in '\n' may add lines). */
static ifpm_scene *load_edited(int line, const char *replacement) {
  char text[2048] = "";
  const char *cursor = valid_scene;
  for (int number = 1; *cursor; ++number) {
    const char *end = strchr(cursor, '\n');
    if (number == line)
      strcat(text, replacement);
    else
      strncat(text, cursor, (size_t)(end - cursor + 1));
    cursor = end + 1;
  }
  return ifpm_scene_load_string(text, "bad.ini");
}

static void assert_refused(int line, const char *replacement, const char *expected) {
  ifpm_scene *scene = load_edited(line, replacement);
  if (scene) {
    ifpm_scene_free(scene);
    fail_msg("line %d = '%s' was accepted", line, replacement);
  }
  if (strstr(ifpm_last_error(), expected) == NULL)
    fail_msg("message '%s' does not contain '%s'", ifpm_last_error(), expected);
}

static void malformed_scenes_are_refused(void **state) {
  (void)state;
  ifpm_scene *scene = load_edited(0, "");
  assert_non_null(scene); /* the unedited scene is valid */
  ifpm_scene_free(scene);

  assert_refused(12, "difusion = 1\n", "bad.ini:12: [effects] difusion: unknown key");
  assert_refused(11, "[efects]\n", "bad.ini:11: [efects]: unknown section");
  assert_refused(12, "diffusion = 1.0.5\n", "bad.ini:12: [effects] diffusion: '1.0.5' is not a number");
  assert_refused(14, "t_end = fast\n", "bad.ini:14: [time] t_end: 'fast' is not a number");
  assert_refused(10, "initial = sin(pi*x\n", "bad.ini:10: [field] initial: bad expression 'sin(pi*x'");
  assert_refused(10, "initial = w*x\n", "bad.ini:10: [field] initial: bad expression 'w*x'");
  assert_refused(14, "\n", "bad.ini:13: [time] t_end: required key is missing");
  assert_refused(3, "\n", "bad.ini:1: [scene] method: required key is missing");
  const char *no_time_section = strstr(valid_scene, "[time]");
  char truncated[1024];
  snprintf(truncated, sizeof truncated, "%.*s", (int)(no_time_section - valid_scene), valid_scene);
  assert_null(ifpm_scene_load_string(truncated, "bad.ini"));
  assert_non_null(
      strstr(ifpm_last_error(), "bad.ini:12: [time] t_end: required key is missing (there is no [time] section)"));
  assert_refused(6, "n = 9\n", "bad.ini:6: [particles] n: expected 2 whole numbers");
  assert_refused(6, "n = 9 9.5\n", "bad.ini:6: [particles] n: '9.5' is not a whole number");
  assert_refused(2, "dim = 4\n", "bad.ini:2: [scene] dim: must be 1, 2 or 3");
  assert_refused(3, "method = fem\n", "bad.ini:3: [scene] method: unknown method 'fem' (sph, fpm, ifpm)");
  assert_refused(12, "diffusion = 1\ndiffusion = 2\n",
                 "bad.ini:13: [effects] diffusion: given twice (first on line 12)");
  assert_refused(12, "\n", "bad.ini:11: [effects]: no effect given");
  assert_refused(12, "diffusion 1\n", "bad.ini:12: syntax error");
  assert_refused(8, "hi = 1 0\n", "bad.ini:8: [particles] hi: hi[1] = 0 is not above lo[1] = 0");
  assert_refused(12, "diffusion = -1\n", "bad.ini:12: [effects] diffusion: must be >= 0");
  assert_refused(12, "advection = 1\n", "bad.ini:12: [effects] advection: expected 2 numbers");
  assert_refused(12, "diffusion = 1\n[boundary]\ndirichlet = 0\nneumann = 0\n",
                 "bad.ini:15: [boundary] neumann: give either dirichlet or neumann, not both");
  assert_refused(10, "initial = sin(pi*z)\n",
                 "bad.ini:10: [field] initial: 'sin(pi*z)' uses z, but the scene has dim = 2");
  assert_refused(1, "dim = 2\n[scene]\n", "bad.ini:1: dim: key outside any [section]");

  assert_null(ifpm_scene_load_file(IFPM_SCENES_DIR "/no_such_scene.ini"));
  assert_non_null(strstr(ifpm_last_error(), "no_such_scene.ini"));
}

/* ---- overrides -------------------------------------------------------------------------- */

static void overrides(void **state) {
  (void)state;
  ifpm_scene *scene = load_edited(0, "");
  assert_non_null(scene);
  ASSERT_OK(ifpm_scene_set(scene, "effects.diffusion", "0.5"));
  assert_string_equal(ifpm_scene_get(scene, "effects.diffusion"), "0.5");
  assert_string_equal(ifpm_scene_get(scene, "time.integrator"), "rk4"); /* a default */
  assert_null(ifpm_scene_get(scene, "effects.advection"));

  /* refused values name the key and leave the scene as it was */
  assert_int_equal(ifpm_scene_set(scene, "effects.diffusion", "much"), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "bad.ini (override): [effects] diffusion: 'much' is not a number"));
  assert_string_equal(ifpm_scene_get(scene, "effects.diffusion"), "0.5");
  assert_int_equal(ifpm_scene_set(scene, "effects.difusion", "1"), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "unknown key 'effects.difusion'"));
  assert_int_equal(ifpm_scene_set(scene, "scene.method", ""), IFPM_EINVAL); /* required */

  /* an empty value removes an effect; keys that only make sense together go in one call */
  ASSERT_OK(ifpm_scene_set(scene, "effects.advection", "1 0"));
  ASSERT_OK(ifpm_scene_set(scene, "effects.diffusion", ""));
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_DIFFUSION), 0);
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_ADVECTION), 1);
  assert_int_equal(ifpm_scene_set(scene, "particles.layout", "random"), IFPM_EINVAL); /* n = 9 9 */
  const char *keys[] = {"particles.layout", "particles.n"}, *values[] = {"random", "100"};
  ASSERT_OK(ifpm_scene_set_many(scene, 2, keys, values));
  const char *bad_values[] = {"grid", "100"}; /* a grid needs two counts: nothing changes */
  assert_int_equal(ifpm_scene_set_many(scene, 2, keys, bad_values), IFPM_EINVAL);
  assert_string_equal(ifpm_scene_get(scene, "particles.layout"), "random");

  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_size(scene), 100);
  assert_int_equal(ifpm_scene_set(scene, "effects.reaction", "1"), IFPM_ESTATE);
  step_times(scene, 2);
  assert_int_equal(total_laplacians(scene), 0);
  ifpm_scene_free(scene);
}

/* ---- layouts, time step, API misuse ----------------------------------------------------- */

static void random_layout_is_reproducible(void **state) {
  (void)state;
  const char *text = "[scene]\ndim = 2\nmethod = sph\n[particles]\nlayout = random\nn = 50\nlo = -1 2\nhi = 3 2.5\n"
                     "seed = 7\n[field]\ninitial = 1\n[effects]\nreaction = 1\n[time]\nt_end = 1\n";
  ifpm_scene *a = ifpm_scene_load_string(text, "r.ini"), *b = ifpm_scene_load_string(text, "r.ini");
  ifpm_scene *c = ifpm_scene_load_string(text, "r.ini");
  ASSERT_OK(ifpm_scene_set(c, "particles.seed", "8"));
  ASSERT_OK(ifpm_scene_start(a)), ASSERT_OK(ifpm_scene_start(b)), ASSERT_OK(ifpm_scene_start(c));
  double xa[100], xb[100], xc[100];
  ASSERT_OK(ifpm_scene_get_positions(a, xa));
  ASSERT_OK(ifpm_scene_get_positions(b, xb));
  ASSERT_OK(ifpm_scene_get_positions(c, xc));
  assert_memory_equal(xa, xb, sizeof xa);
  assert_memory_not_equal(xa, xc, sizeof xa);
  for (int i = 0; i < 50; ++i) {
    assert_true(xa[2 * i] >= -1 && xa[2 * i] < 3);
    assert_true(xa[2 * i + 1] >= 2 && xa[2 * i + 1] < 2.5);
  }
  ifpm_scene_free(a), ifpm_scene_free(b), ifpm_scene_free(c);
}

static void file_layout(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char csv[600], bad_csv[600], text[1400];
  snprintf(csv, sizeof csv, "%s/points.csv", directory);
  snprintf(bad_csv, sizeof bad_csv, "%s/bad.csv", directory);
  FILE *out = fopen(csv, "w");
  assert_non_null(out);
  fprintf(out, "x,y,volume\n0,0,0.25\n1,0,0.25\n# a comment\n0,1,0.25\n1,1,0.25\n0.5,0.5,0.5\n");
  fclose(out);
  out = fopen(bad_csv, "w");
  assert_non_null(out);
  fprintf(out, "x,y\n0,0\n1,zero\n");
  fclose(out);
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = sph\n[particles]\nlayout = file\nfile = %s\n[field]\ninitial = x + y\n"
           "[effects]\nreaction = 1\n[time]\nt_end = 1\n", csv);
  ifpm_scene *scene = ifpm_scene_load_string(text, "file.ini");
  if (!scene) fail_msg("%s", ifpm_last_error());
  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_size(scene), 5);
  double x[10], u[5];
  unsigned region[5];
  ASSERT_OK(ifpm_scene_get_positions(scene, x));
  ASSERT_OK(ifpm_scene_get_field(scene, u));
  ASSERT_OK(ifpm_scene_get_regions(scene, region));
  IFPM_ASSERT_NEAR(x[8], 0.5, 0.0);
  IFPM_ASSERT_NEAR(u[4], 1.0, 1e-15);
  assert_int_equal(region[0], IFPM_SCENE_REGION_BOUNDARY); /* a corner of the bounding box */
  ifpm_scene_free(scene);

  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = sph\n[particles]\nlayout = file\nfile = %s\n[field]\ninitial = 1\n"
           "[effects]\nreaction = 1\n[time]\nt_end = 1\n", bad_csv);
  assert_null(ifpm_scene_load_string(text, "file.ini"));
  char expected[700];
  snprintf(expected, sizeof expected, "file.ini:6: [particles] file: %s:3: '1,zero' is not a row of numbers", bad_csv);
  if (!strstr(ifpm_last_error(), expected)) fail_msg("message '%s'", ifpm_last_error());
  remove(csv), remove(bad_csv), rmdir(directory);
}

/* ---- supports that fit the cloud --------------------------------------------------------- */

/* Element i of the van der Corput sequence in base b (the Halton sequence's coordinates). */
static double radical_inverse(unsigned i, unsigned base) {
  double value = 0, digit_weight = 1;
  for (; i > 0; i /= base) {
    digit_weight /= base;
    value += digit_weight * (i % base);
  }
  return value;
}

/* A graded cloud of the unit square: the Halton points 1..n of bases 2 and 3, each coordinate
 * mapped by g(s) = (10^s - 1) / 9, so the spacing grows 10x along each axis from (0, 0) to
 * (1, 1) (0.017 to 0.17 for n = 400). Written to path as x,y rows; deterministic. */
static void write_graded_cloud(const char *path, unsigned n) {
  FILE *out = fopen(path, "w");
  assert_non_null(out);
  fprintf(out, "x,y\n");
  for (unsigned i = 1; i <= n; ++i)
    fprintf(out, "%.17g,%.17g\n", (pow(10, radical_inverse(i, 2)) - 1) / 9, (pow(10, radical_inverse(i, 3)) - 1) / 9);
  fclose(out);
}

/* The slowest heat mode on the graded cloud, with the exact values on the band; the method, the
 * Laplacian and the supports as given. Returns the errors at t_end, after checking the field is
 * finite. */
static struct errors graded_heat(const char *csv, const char *method, const char *laplacian,
                                 const char *support_neighbours, const char *volumes) {
  char text[1400];
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = %s\nlaplacian = %s\nsupport_neighbours = %s\n"
           "[particles]\nlayout = file\nfile = %s\nlo = 0 0\nhi = 1 1\nvolumes = %s\n"
           "[field]\ninitial = sin(pi*x) * sin(pi*y)\n[effects]\ndiffusion = 1\n"
           "[boundary]\ndirichlet = exp(-2*pi^2*t) * sin(pi*x) * sin(pi*y)\n[time]\nt_end = 0.02\n"
           "[output]\nexact = exp(-2*pi^2*t) * sin(pi*x) * sin(pi*y)\n",
           method, laplacian, support_neighbours, csv, volumes);
  ifpm_scene *scene = ifpm_scene_load_string(text, "graded.ini");
  if (!scene) fail_msg("%s", ifpm_last_error());
  const struct errors e = run_to_end(scene);
  assert_int_equal(ifpm_scene_size(scene), 400);
  double u[400];
  ASSERT_OK(ifpm_scene_get_field(scene, u));
  int finite = 1;
  for (int i = 0; i < 400; ++i) finite = finite && isfinite(u[i]);
  assert_true(finite);
  print_message("graded %s %s k = %s volumes = %s: l2 %.4g, linf %.4g\n", method, laplacian, support_neighbours,
                volumes, e.l2, e.linf);
  ifpm_scene_free(scene);
  return e;
}

/* On the graded cloud FPM's div(grad) with one h (1.2 mean spacings: too wide where the cloud is
 * fine, too narrow where it is coarse) grows without bound (l2 3.4e108 measured); supports from
 * the 9th neighbour make it stable and accurate (l2 1.20e-2, linf 8.77e-2), more so with volumes
 * from the number density (l2 9.25e-3, linf 6.17e-2). The positive stencil (FPM's default)
 * takes its candidates from the same supports and does better still (l2 3.94e-3; 1.25e-2 when
 * it kept the kernel's h). SPH's Brookshaw form gains from density volumes and more from the
 * supports (l2 0.145 with box volume / n, 0.0804 with density volumes, 0.0278 with both). */
static void graded_cloud_with_supports(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char csv[600];
  snprintf(csv, sizeof csv, "%s/graded.csv", directory);
  write_graded_cloud(csv, 400);

  ASSERT_ABOVE(graded_heat(csv, "fpm", "div_grad", "0", "auto").l2, 1e3);
  const struct errors fitted = graded_heat(csv, "fpm", "div_grad", "9", "auto");
  ASSERT_BELOW(fitted.l2, 2.4e-2);
  ASSERT_BELOW(fitted.linf, 0.18);
  const struct errors fitted_density = graded_heat(csv, "fpm", "div_grad", "9", "density");
  ASSERT_BELOW(fitted_density.l2, 1.9e-2);
  ASSERT_BELOW(fitted_density.linf, 0.13);
  ASSERT_BELOW(graded_heat(csv, "fpm", "positive", "9", "auto").l2, 8e-3);

  const double sph_box = graded_heat(csv, "sph", "brookshaw", "0", "auto").l2;
  const double sph_density = graded_heat(csv, "sph", "brookshaw", "0", "density").l2;
  const double sph_fitted = graded_heat(csv, "sph", "brookshaw", "9", "density").l2;
  ASSERT_BELOW(sph_density, 0.7 * sph_box);
  ASSERT_BELOW(sph_fitted, 0.5 * sph_density);
  ASSERT_BELOW(sph_fitted, 0.056);
  remove(csv), rmdir(directory);
}

/* The supports' keys are checked like every other: defaults, refused values naming the key. */
static void support_keys(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char csv[600], with_volumes[600], text[1400];
  snprintf(csv, sizeof csv, "%s/graded.csv", directory);
  snprintf(with_volumes, sizeof with_volumes, "%s/volumes.csv", directory);
  write_graded_cloud(csv, 400);
  FILE *out = fopen(with_volumes, "w");
  assert_non_null(out);
  fprintf(out, "0,0,0.25\n1,0,0.25\n0,1,0.25\n1,1,0.25\n0.5,0.5,0.5\n");
  fclose(out);
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = fpm\n[particles]\nlayout = file\nfile = %s\n[field]\ninitial = x\n"
           "[effects]\nadvection = 1 0\n[time]\nt_end = 0.01\n", csv);
  ifpm_scene *scene = ifpm_scene_load_string(text, "supports.ini");
  if (!scene) fail_msg("%s", ifpm_last_error());
  assert_string_equal(ifpm_scene_get(scene, "scene.support_neighbours"), "0");
  assert_string_equal(ifpm_scene_get(scene, "scene.support_factor"), "1.5");
  assert_string_equal(ifpm_scene_get(scene, "particles.volumes"), "auto");
  const struct {
    const char *key, *value, *message;
  } refused[] = {
      {"scene.support_neighbours", "400", "supports.ini (override): [scene] support_neighbours: '400': there are only 399 other particles"},
      {"scene.support_neighbours", "2.5", "[scene] support_neighbours: '2.5' is not a whole number >= 0"},
      {"scene.support_neighbours", "-1", "[scene] support_neighbours: '-1' is not a whole number >= 0"},
      {"scene.support_factor", "1", "[scene] support_factor: must be > 1"},
      {"scene.support_factor", "wide", "[scene] support_factor: 'wide' is not a number"},
      {"particles.volumes", "voronoi", "[particles] volumes: unknown value 'voronoi' (auto, density)"},
  };
  for (size_t r = 0; r < sizeof refused / sizeof refused[0]; ++r) {
    assert_int_equal(ifpm_scene_set(scene, refused[r].key, refused[r].value), IFPM_EINVAL);
    if (!strstr(ifpm_last_error(), refused[r].message)) fail_msg("message '%s'", ifpm_last_error());
  }
  ASSERT_OK(ifpm_scene_set(scene, "scene.support_neighbours", "399"));  /* every other particle */
  ASSERT_OK(ifpm_scene_set(scene, "scene.support_neighbours", "9"));
  ASSERT_OK(ifpm_scene_set(scene, "scene.support_factor", "2"));
  ASSERT_OK(ifpm_scene_set(scene, "particles.volumes", "density"));
  assert_string_equal(ifpm_scene_get(scene, "scene.support_neighbours"), "9");
  /* FPM's gradient with supports from the 9th neighbour: exact for u = x, so advection along x
     makes du/dt = -1 everywhere. */
  ASSERT_OK(ifpm_scene_start(scene));
  double dudt[400];
  ASSERT_OK(ifpm_scene_rhs(scene, dudt));
  double worst = 0;
  for (int i = 0; i < 400; ++i) worst = fmax(worst, fabs(dudt[i] + 1));
  ASSERT_BELOW(worst, 1e-12);
  ifpm_scene_free(scene);

  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = sph\n[particles]\nlayout = file\nfile = %s\nvolumes = density\n"
           "[field]\ninitial = 1\n[effects]\nreaction = 1\n[time]\nt_end = 1\n", with_volumes);
  assert_null(ifpm_scene_load_string(text, "volumes.ini"));
  if (!strstr(ifpm_last_error(), "volumes.ini:7: [particles] volumes: density would replace the volumes the file gives"))
    fail_msg("message '%s'", ifpm_last_error());
  remove(csv), remove(with_volumes), rmdir(directory);
}

/* dt = auto on heat2d: 0.25 / (D (1/dx^2 + 1/dy^2)) = 1.2207e-4 with dx = 1/32, shortened to
 * 410 equal steps of 0.05/410. An explicit dt is shortened the same way. */
static void time_step(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("heat2d.ini", NULL);
  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_total_steps(scene), 410);
  IFPM_ASSERT_NEAR(ifpm_scene_dt(scene), 0.05 / 410, 1e-18);
  ifpm_scene_free(scene);
  scene = shipped("heat2d.ini", "time.dt", "0.01", NULL);
  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_total_steps(scene), 5);
  ifpm_scene_free(scene);
  scene = shipped("heat2d.ini", "time.dt", "0.003", NULL);
  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_total_steps(scene), 17);
  IFPM_ASSERT_NEAR(ifpm_scene_dt(scene), 0.05 / 17, 1e-18);
  ifpm_scene_free(scene);
}

/* An explicit step 80x the stable one: Euler amplifies the stiffest mode every step. */
static void divergence_is_reported(void **state) {
  (void)state;
  ifpm_scene *scene = shipped("heat2d.ini", "time.dt", "0.01", "time.integrator", "euler", "time.t_end", "10",
                              "scene.method", "sph", NULL);
  const int status = ifpm_scene_run(scene, NULL, NULL);
  assert_int_equal(status, IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "the time stepping diverged at t = "));
  ifpm_scene_free(scene);
}

static int progress_calls;
static void count_progress(size_t step, size_t total_steps, double t, void *user) {
  (void)t;
  assert_ptr_equal(user, &progress_calls);
  assert_true(step >= 1 && step <= total_steps);
  ++progress_calls;
}

static void api_misuse(void **state) {
  (void)state;
  double value[4];
  assert_null(ifpm_scene_load_file(NULL));
  assert_null(ifpm_scene_load_string(NULL, "x"));
  ifpm_scene_free(NULL);
  assert_int_equal(ifpm_scene_set(NULL, "effects.diffusion", "1"), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_step(NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_size(NULL), 0);
  assert_null(ifpm_scene_get(NULL, "scene.dim"));
  assert_null(ifpm_scene_effect_name(17));

  ifpm_scene *scene = load_edited(0, "");
  assert_int_equal(ifpm_scene_get_field(scene, value), IFPM_ESTATE);
  assert_int_equal(ifpm_scene_write_output(scene), IFPM_ESTATE);
  assert_int_equal(ifpm_scene_errors(scene, value, NULL, NULL), IFPM_EINVAL); /* no exact */
  assert_int_equal(ifpm_scene_effect_stats(scene, -1, NULL, NULL, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_set(scene, "scene.method", NULL), IFPM_EINVAL);
  ASSERT_OK(ifpm_scene_set(scene, "time.dt", "0.001"));
  progress_calls = 0;
  ASSERT_OK(ifpm_scene_run(scene, count_progress, &progress_calls));
  assert_int_equal(progress_calls, 10);
  assert_int_equal(ifpm_scene_steps_taken(scene), 10);
  IFPM_ASSERT_NEAR(ifpm_scene_time(scene), 0.01, 0.0);
  assert_int_equal(ifpm_scene_get_field(scene, NULL), IFPM_EINVAL);
  ifpm_scene_free(scene);
}

/* ---- the distribution hook, over threads ------------------------------------------------- */

/* ifpm_scene_distribution's collectives between THREADS threads of this process, one scene
 * each: what libifpm_mpi does over MPI, here without it, so that the hook is tested in builds
 * without MPI too. */
enum { THREADS = 3, MESSAGE_SIZE = 1024 };
static pthread_barrier_t distribution_barrier;
static double *gathered;
static size_t gathered_capacity;
static int statuses[THREADS];
static char messages[THREADS][MESSAGE_SIZE];
static int freed_users;

static int thread_allgather(void *user, const double *block, const size_t *counts, double *all) {
  const size_t rank = (size_t)(uintptr_t)user;
  size_t offset = 0, total = 0;
  for (size_t r = 0; r < THREADS; ++r) total += counts[r];
  for (size_t r = 0; r < rank; ++r) offset += counts[r];
  if (rank == 0 && total > gathered_capacity) {
    free(gathered);
    gathered = malloc(total * sizeof *gathered);
    gathered_capacity = total;
  }
  pthread_barrier_wait(&distribution_barrier);
  memcpy(gathered + offset, block, counts[rank] * sizeof *block);
  pthread_barrier_wait(&distribution_barrier);
  memcpy(all, gathered, total * sizeof *all);
  pthread_barrier_wait(&distribution_barrier);
  return IFPM_SUCCESS;
}

static int thread_agree(void *user, int status, char *message, size_t capacity) {
  const size_t rank = (size_t)(uintptr_t)user;
  statuses[rank] = status;
  snprintf(messages[rank], MESSAGE_SIZE, "%s", status != IFPM_SUCCESS ? message : "");
  pthread_barrier_wait(&distribution_barrier);
  int agreed = IFPM_SUCCESS;
  for (size_t r = 0; r < THREADS && agreed == IFPM_SUCCESS; ++r)
    if (statuses[r] != IFPM_SUCCESS) {
      agreed = statuses[r];
      snprintf(message, capacity, "%s", messages[r]);
    }
  pthread_barrier_wait(&distribution_barrier);
  return agreed;
}

static void thread_free_user(void *user) {
  (void)user;
  __atomic_add_fetch(&freed_users, 1, __ATOMIC_SEQ_CST);
}

struct thread_run {
  size_t rank;
  const char *csv; /* this thread's output file */
  int status;
  char message[MESSAGE_SIZE];
  size_t steps, step_bytes;
  double u[4096];
};

static const char *distributed_scene =
    "[scene]\ndim = 2\nmethod = fpm\n[particles]\nlayout = grid\nn = 17 17\nlo = 0 0\nhi = 1 1\n"
    "[field]\ninitial = sin(pi*x) * sin(pi*y)\n[effects]\ndiffusion = 1\n[boundary]\ndirichlet = 0\n"
    "[time]\nt_end = 0.005\nintegrator = rk2\n";

static void *run_thread(void *argument) {
  struct thread_run *run = argument;
  ifpm_scene *scene = ifpm_scene_load_string(distributed_scene, "threads.ini");
  const ifpm_scene_distribution d = {run->rank, THREADS, thread_allgather, thread_agree,
                                     (void *)(uintptr_t)run->rank, thread_free_user};
  run->status = scene ? ifpm_scene_set_distribution(scene, &d) : IFPM_EINVAL;
  if (run->status == IFPM_SUCCESS) run->status = ifpm_scene_set(scene, "output.csv", run->csv);
  if (run->status == IFPM_SUCCESS) run->status = ifpm_scene_run(scene, NULL, NULL);
  snprintf(run->message, MESSAGE_SIZE, "%s", run->status != IFPM_SUCCESS ? ifpm_last_error() : "");
  if (run->status == IFPM_SUCCESS) {
    run->steps = ifpm_scene_steps_taken(scene);
    ifpm_scene_get_field(scene, run->u);
    ifpm_scene_exchanged_bytes(scene, NULL, &run->step_bytes);
  }
  ifpm_scene_free(scene);
  return NULL;
}

static void run_threads(struct thread_run *runs, const char *const *csv) {
  pthread_barrier_init(&distribution_barrier, NULL, THREADS);
  pthread_t threads[THREADS];
  for (size_t r = 0; r < THREADS; ++r) {
    memset(&runs[r], 0, sizeof runs[r]);
    runs[r].rank = r, runs[r].csv = csv[r];
    assert_int_equal(pthread_create(&threads[r], NULL, run_thread, &runs[r]), 0);
  }
  for (size_t r = 0; r < THREADS; ++r) pthread_join(threads[r], NULL);
  pthread_barrier_destroy(&distribution_barrier);
}

static void distribution_over_threads(void **state) {
  (void)state;
  /* one process, for reference */
  ifpm_scene *serial = ifpm_scene_load_string(distributed_scene, "threads.ini");
  assert_non_null(serial);
  ASSERT_OK(ifpm_scene_run(serial, NULL, NULL));
  const size_t n = ifpm_scene_size(serial), steps = ifpm_scene_steps_taken(serial);
  assert_true(n == 289 && steps > 1);
  double u[289], largest = 0;
  ASSERT_OK(ifpm_scene_get_field(serial, u));
  size_t setup_bytes = 1, step_bytes = 1;
  ASSERT_OK(ifpm_scene_exchanged_bytes(serial, &setup_bytes, &step_bytes));
  assert_true(setup_bytes == 0 && step_bytes == 0);
  ifpm_scene_free(serial);
  for (size_t i = 0; i < n; ++i) largest = fmax(largest, fabs(u[i]));

  /* three threads: the serial field, the others' rows received, rank 0's file alone written */
  const char *csv[THREADS] = {"threads_rank0.csv", "threads_rank1.csv", "threads_rank2.csv"};
  for (size_t r = 0; r < THREADS; ++r) remove(csv[r]);
  freed_users = 0;
  struct thread_run runs[THREADS];
  run_threads(runs, csv);
  for (size_t r = 0; r < THREADS; ++r) {
    if (runs[r].status != IFPM_SUCCESS) fail_msg("rank %zu: %s", r, runs[r].message);
    assert_int_equal(runs[r].steps, steps);
    for (size_t i = 0; i < n; ++i)
      if (!(fabs(runs[r].u[i] - u[i]) <= 1e-12 * largest))
        fail_msg("rank %zu: u[%zu] = %.17g, one process %.17g", r, i, runs[r].u[i], u[i]);
    /* 225 free rows in blocks of 75: two stages of 150 others' rows a step */
    assert_int_equal(runs[r].step_bytes, steps * 2 * 150 * 8);
    assert_int_equal(access(csv[r], F_OK) == 0, r == 0);
  }
  assert_int_equal(freed_users, THREADS);
  remove(csv[0]);

  /* rank 0 cannot write its file: every rank fails with its message */
  const char *bad[THREADS] = {"/proc/ifpm-no-such-directory/u.csv", "threads_rank1.csv", "threads_rank2.csv"};
  run_threads(runs, bad);
  for (size_t r = 0; r < THREADS; ++r) {
    assert_int_equal(runs[r].status, IFPM_EINVAL);
    if (!strstr(runs[r].message, "/proc/ifpm-no-such-directory"))
      fail_msg("rank %zu: message '%s'", r, runs[r].message);
  }
  free(gathered);
  gathered = NULL, gathered_capacity = 0;

  /* the arguments */
  ifpm_scene *scene = ifpm_scene_load_string(distributed_scene, "threads.ini");
  ifpm_scene_distribution d = {0, 0, thread_allgather, thread_agree, NULL, NULL};
  assert_int_equal(ifpm_scene_set_distribution(NULL, &d), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_set_distribution(scene, &d), IFPM_EINVAL); /* size 0 */
  d.size = 2, d.rank = 2;
  assert_int_equal(ifpm_scene_set_distribution(scene, &d), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "rank 2 of 2"));
  d.rank = 1, d.agree = NULL;
  assert_int_equal(ifpm_scene_set_distribution(scene, &d), IFPM_EINVAL);
  d.size = 1, d.rank = 0; /* one process needs no callbacks */
  ASSERT_OK(ifpm_scene_set_distribution(scene, &d));
  ASSERT_OK(ifpm_scene_set_distribution(scene, NULL));
  assert_int_equal(ifpm_scene_exchanged_bytes(NULL, NULL, NULL), IFPM_EINVAL);
  ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_set_distribution(scene, NULL), IFPM_ESTATE);
  ifpm_scene_free(scene);
}

/* ---- output files ----------------------------------------------------------------------- */

static int count_lines(const char *path) {
  FILE *file = fopen(path, "r");
  if (!file) return -1;
  int lines = 0;
  for (int c; (c = fgetc(file)) != EOF;) lines += c == '\n';
  fclose(file);
  return lines;
}

static void remove_tree(const char *path) {
  DIR *directory = opendir(path);
  if (!directory) {
    remove(path);
    return;
  }
  for (struct dirent *entry; (entry = readdir(directory)) != NULL;) {
    if (strcmp(entry->d_name, ".") == 0 || strcmp(entry->d_name, "..") == 0) continue;
    char child[1024];
    snprintf(child, sizeof child, "%s/%s", path, entry->d_name);
    remove_tree(child);
  }
  closedir(directory);
  rmdir(path);
}

static void output_files(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char vtk[600], csv[600], frame[700], index[700];
  snprintf(vtk, sizeof vtk, "%s/frames/heat", directory); /* frames/ does not exist yet */
  snprintf(csv, sizeof csv, "%s/tables/heat.csv", directory);
  ifpm_scene *scene = shipped("heat2d.ini", "particles.n", "9 9", "time.dt", "0.005", "output.every", "4", NULL);
  ASSERT_OK(ifpm_scene_set(scene, "output.vtk", vtk));
  ASSERT_OK(ifpm_scene_set(scene, "output.csv", csv));
  ASSERT_OK(ifpm_scene_run(scene, NULL, NULL)); /* 10 steps: rows at 0, 4, 8, 10 */
  assert_int_equal(count_lines(csv), 1 + 4);
  FILE *file = fopen(csv, "r");
  char header[512];
  assert_non_null(fgets(header, sizeof header, file));
  fclose(file);
  const char *required = "step,t,l2_error,linf_error,gradient_applications,laplacian_applications";
  assert_true(strncmp(header, required, strlen(required)) == 0);
  snprintf(frame, sizeof frame, "%s_000008.vtp", vtk);
  snprintf(index, sizeof index, "%s.pvd", vtk);
  assert_true(count_lines(frame) > 81);
  assert_int_equal(count_lines(index), 4 + 5); /* four frames */
  ifpm_scene_free(scene);
  remove_tree(directory);
}

/* A progress callback that asks the run to stop at step 5. */
static void stop_at_five(size_t step, size_t total_steps, double t, void *user) {
  (void)total_steps, (void)t;
  if (step == 5) ASSERT_OK(ifpm_scene_stop(user));
}

/* ifpm_scene_stop() from the callback: the run returns after step 5 with that step's CSV row
 * written (output.every = 4 would not), and a second run goes on to t_end. */
static void run_stops_when_asked(void **state) {
  (void)state;
  char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
  assert_non_null(mkdtemp(directory));
  char csv[600];
  snprintf(csv, sizeof csv, "%s/heat.csv", directory);
  ifpm_scene *scene = shipped("heat2d.ini", "particles.n", "9 9", "time.dt", "0.005", "output.every", "4", NULL);
  ASSERT_OK(ifpm_scene_set(scene, "output.csv", csv));
  ASSERT_OK(ifpm_scene_stop(scene)); /* outside a run: forgotten when the run begins */
  ASSERT_OK(ifpm_scene_run(scene, stop_at_five, scene));
  assert_int_equal(ifpm_scene_steps_taken(scene), 5);
  IFPM_ASSERT_NEAR(ifpm_scene_time(scene), 0.025, 1e-15);
  assert_int_equal(count_lines(csv), 1 + 3); /* rows at 0, 4 and 5 */
  ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
  assert_int_equal(ifpm_scene_steps_taken(scene), 10);
  assert_int_equal(count_lines(csv), 1 + 5); /* then 8 and 10 */
  assert_int_equal(ifpm_scene_stop(NULL), IFPM_EINVAL);
  ifpm_scene_free(scene);
  remove_tree(directory);
}

/* ---- a failed step ---------------------------------------------------------------------- */

/* The whole file at path, NUL-terminated (size bytes before the NUL); NULL if it cannot be read. */
static char *read_whole_file(const char *path, size_t *size) {
  FILE *file = fopen(path, "rb");
  if (!file) return NULL;
  size_t capacity = 4096, length = 0;
  char *text = malloc(capacity);
  for (size_t got; text && (got = fread(text + length, 1, capacity - length - 1, file)) > 0;) {
    length += got;
    if (capacity - length - 1 == 0) text = realloc(text, capacity *= 2);
  }
  fclose(file);
  if (text) text[length] = '\0';
  *size = length;
  return text;
}

/* Everything a failed step must leave as it was. */
struct scene_state {
  double *field;
  double time, l2, linf, next_to_boundary;
  size_t steps;
  ifpm_scene_counts counts;
  size_t effect_counts[IFPM_SCENE_EFFECT_COUNT][2];
  double effect_seconds[IFPM_SCENE_EFFECT_COUNT], step_seconds;
  char *files[3]; /* the CSV, the .pvd and the last frame */
  size_t file_sizes[3];
};

static void capture(ifpm_scene *scene, char *const paths[3], struct scene_state *state) {
  state->field = malloc(ifpm_scene_size(scene) * sizeof *state->field);
  assert_non_null(state->field);
  ASSERT_OK(ifpm_scene_get_field(scene, state->field));
  state->time = ifpm_scene_time(scene);
  state->steps = ifpm_scene_steps_taken(scene);
  ASSERT_OK(ifpm_scene_errors(scene, &state->l2, &state->linf, &state->next_to_boundary));
  ASSERT_OK(ifpm_scene_operation_counts(scene, &state->counts));
  for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e)
    ASSERT_OK(ifpm_scene_effect_stats(scene, e, &state->effect_counts[e][0], &state->effect_counts[e][1],
                                      &state->effect_seconds[e]));
  state->step_seconds = ifpm_scene_step_seconds(scene);
  for (int f = 0; f < 3; ++f) {
    state->files[f] = read_whole_file(paths[f], &state->file_sizes[f]);
    if (!state->files[f]) fail_msg("cannot read %s", paths[f]);
  }
}

static void assert_same_state(ifpm_scene *scene, char *const paths[3], const struct scene_state *before,
                              const char *when) {
  struct scene_state now;
  capture(scene, paths, &now);
  const size_t n = ifpm_scene_size(scene);
  if (memcmp(now.field, before->field, n * sizeof *now.field) != 0) fail_msg("%s: the field changed", when);
  if (now.time != before->time || now.steps != before->steps)
    fail_msg("%s: t = %.17g after %zu steps, was %.17g after %zu", when, now.time, now.steps, before->time,
             before->steps);
  if (now.l2 != before->l2 || now.linf != before->linf || now.next_to_boundary != before->next_to_boundary)
    fail_msg("%s: the errors changed", when);
  assert_counts_equal(&now.counts, &before->counts, when);
  assert_memory_equal(now.effect_counts, before->effect_counts, sizeof now.effect_counts);
  assert_memory_equal(now.effect_seconds, before->effect_seconds, sizeof now.effect_seconds);
  IFPM_ASSERT_NEAR(now.step_seconds, before->step_seconds, 0.0);
  for (int f = 0; f < 3; ++f)
    if (now.file_sizes[f] != before->file_sizes[f] || memcmp(now.files[f], before->files[f], now.file_sizes[f]) != 0)
      fail_msg("%s: %s changed", when, paths[f]);
  free(now.field);
  for (int f = 0; f < 3; ++f) free(now.files[f]);
}

static size_t stop_step;
static void stop_at_stop_step(size_t step, size_t total_steps, double t, void *user) {
  (void)total_steps, (void)t;
  if (step == stop_step) ASSERT_OK(ifpm_scene_stop(user));
}

/* A step that fails changes nothing: heat2d on 9 x 9 particles far above the stable step, the
 * positive stencil with Euler at dt = 100 (fails in the check of the new field, measured at
 * step 73) and div_grad with RK4 at dt = 1 (fails inside a stage, in the approximator, step 57).
 * The run goes to the step before the failing one, writing the CSV and a frame there; then the
 * failing step, twice, and a run: each fails with the same message and leaves the field, time,
 * steps, errors, statistics and files byte for byte as they were. */
static void failed_step_changes_nothing(void **state) {
  (void)state;
  const struct {
    const char *laplacian, *integrator, *dt;
  } cases[] = {{"positive", "euler", "100"}, {"div_grad", "rk4", "1"}};
  for (int c = 0; c < 2; ++c) {
    const char *keys[] = {"particles.n", "time.dt", "time.t_end", "time.integrator", "scene.laplacian", "output.every"};
    const char *values[] = {"9 9", cases[c].dt, "100000", cases[c].integrator, cases[c].laplacian, "1000000"};
    /* where it fails */
    ifpm_scene *probe = shipped("heat2d.ini", NULL);
    ASSERT_OK(ifpm_scene_set_many(probe, 6, keys, values));
    assert_int_equal(ifpm_scene_run(probe, NULL, NULL), IFPM_EDOM);
    stop_step = ifpm_scene_steps_taken(probe);
    print_message("%s, %s, dt = %s: the step after %zu fails\n", cases[c].laplacian, cases[c].integrator,
                  cases[c].dt, stop_step);
    assert_true(stop_step > 10 && stop_step < 1000);
    ifpm_scene_free(probe);

    char directory[] = "/tmp/ifpm-scene-test-XXXXXX";
    assert_non_null(mkdtemp(directory));
    char vtk[600], csv[600], index[700], frame[700], next_frame[700];
    snprintf(vtk, sizeof vtk, "%s/heat", directory);
    snprintf(csv, sizeof csv, "%s/heat.csv", directory);
    snprintf(index, sizeof index, "%s.pvd", vtk);
    snprintf(frame, sizeof frame, "%s_%06zu.vtp", vtk, stop_step);
    snprintf(next_frame, sizeof next_frame, "%s_%06zu.vtp", vtk, stop_step + 1);
    ifpm_scene *scene = shipped("heat2d.ini", NULL);
    ASSERT_OK(ifpm_scene_set_many(scene, 6, keys, values));
    ASSERT_OK(ifpm_scene_set(scene, "output.vtk", vtk));
    ASSERT_OK(ifpm_scene_set(scene, "output.csv", csv));
    ASSERT_OK(ifpm_scene_run(scene, stop_at_stop_step, scene));
    assert_int_equal(ifpm_scene_steps_taken(scene), stop_step);
    char *const paths[3] = {csv, index, frame};
    struct scene_state before;
    capture(scene, paths, &before);
    assert_int_equal(count_lines(csv), 1 + 2); /* rows at 0 and stop_step */

    assert_int_equal(ifpm_scene_step(scene), IFPM_EDOM);
    char message[1024];
    snprintf(message, sizeof message, "%s", ifpm_last_error());
    assert_non_null(strstr(message, "the time stepping diverged at t = "));
    assert_same_state(scene, paths, &before, "after the failed step");
    assert_int_equal(ifpm_scene_step(scene), IFPM_EDOM); /* from the same field: the same failure */
    assert_string_equal(ifpm_last_error(), message);
    assert_same_state(scene, paths, &before, "after the second failed step");
    assert_int_equal(ifpm_scene_run(scene, NULL, NULL), IFPM_EDOM);
    assert_string_equal(ifpm_last_error(), message);
    assert_same_state(scene, paths, &before, "after the failed run");
    assert_int_equal(access(next_frame, F_OK), -1);

    free(before.field);
    for (int f = 0; f < 3; ++f) free(before.files[f]);
    ifpm_scene_free(scene);
    remove_tree(directory);
  }
}

/* test_scene [--only PATTERN | --skip PATTERN]: the shipped scenes' full runs (shipped_*) are
 * registered apart, so that the sanitizer run can leave them out. */
int main(int argc, char **argv) {
  if (argc == 3 && strcmp(argv[1], "--only") == 0)
    cmocka_set_test_filter(argv[2]);
  else if (argc == 3 && strcmp(argv[1], "--skip") == 0)
    cmocka_set_skip_filter(argv[2]);
  else if (argc != 1) {
    fprintf(stderr, "usage: %s [--only PATTERN | --skip PATTERN]\n", argv[0]);
    return 2;
  }
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(advection_only_computes_no_laplacian),
      cmocka_unit_test(reaction_and_source_compute_no_derivative),
      cmocka_unit_test(laplacian_counts_per_method_and_integrator),
      cmocka_unit_test(operation_counts_follow_the_effects),
      cmocka_unit_test(shipped_heat2d_fpm_error),
      cmocka_unit_test(shipped_heat2d_methods_compared),
      cmocka_unit_test(shipped_advection1d_error),
      cmocka_unit_test(shipped_reaction_diffusion2d_error),
      cmocka_unit_test(shipped_heat2d_random_error),
      cmocka_unit_test(shipped_random_particles_keep_the_maximum_principle),
      cmocka_unit_test(hard_particle_sets_stay_stable),
      cmocka_unit_test(laplacian_orders),
      cmocka_unit_test(shipped_heat2d_solution_orders),
      cmocka_unit_test(neumann_orders),
      cmocka_unit_test(malformed_scenes_are_refused),
      cmocka_unit_test(overrides),
      cmocka_unit_test(random_layout_is_reproducible),
      cmocka_unit_test(file_layout),
      cmocka_unit_test(graded_cloud_with_supports),
      cmocka_unit_test(support_keys),
      cmocka_unit_test(time_step),
      cmocka_unit_test(divergence_is_reported),
      cmocka_unit_test(failed_step_changes_nothing),
      cmocka_unit_test(api_misuse),
      cmocka_unit_test(distribution_over_threads),
      cmocka_unit_test(output_files),
      cmocka_unit_test(run_stops_when_asked),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
