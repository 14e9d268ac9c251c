/* Flows: particles that move with a weakly compressible fluid (doc/scenes.md, "Flows").
 * Taylor–Green's error falls with resolution for FPM and stays finite for SPH; the work done
 * is exactly what the effects ask for; a uniform acceleration is integrated exactly; the
 * periodic grid is cell-centred and jitter stays within its bound; the CSV's columns agree
 * with the getters; malformed flows are refused naming the key, a step that fails changes
 * nothing, a particle leaving a box that is not periodic fails the step.
 *
 * Every error bound below is at most about twice the value measured when the bound was set
 * (release build, gcc 12, x86-64); the measured value is written next to it. */
#define _POSIX_C_SOURCE 200809L

#include <unistd.h>

#include "ifpm_test.h"

static const double pi = M_PI;

#ifndef IFPM_SCENES_DIR
#error "IFPM_SCENES_DIR must name examples/scenes"
#endif

/* taylor_green.ini without output files, plus (key, value) overrides ending in NULL. */
static ifpm_scene *taylor_green(const char *first_key, ...) {
  char path[512];
  snprintf(path, sizeof path, "%s/taylor_green.ini", IFPM_SCENES_DIR);
  ifpm_scene *scene = ifpm_scene_load_file(path);
  if (!scene) fail_msg("loading %s: %s", path, ifpm_last_error());
  const char *keys[16] = {"output.vtk", "output.csv"}, *values[16] = {"", ""};
  size_t count = 2;
  va_list args;
  va_start(args, first_key);
  for (const char *key = first_key; count < 16 && key != NULL; key = va_arg(args, const char *), ++count) {
    keys[count] = key;
    values[count] = va_arg(args, const char *);
  }
  va_end(args);
  IFPM_ASSERT_OK(ifpm_scene_set_many(scene, count, keys, values));
  return scene;
}

struct flow_errors {
  double l1_velocity, linf_velocity, l1_pressure;
};

/* Taylor–Green's errors at the scene's time, computed here from the getters (PySPH's definitions). */
static struct flow_errors taylor_green_errors(const ifpm_scene *scene) {
  const size_t n = ifpm_scene_size(scene);
  double *x = malloc(2 * n * sizeof *x), *v = malloc(2 * n * sizeof *v), *p = malloc(n * sizeof *p);
  assert_non_null(x), assert_non_null(v), assert_non_null(p);
  IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x));
  IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v));
  IFPM_ASSERT_OK(ifpm_scene_get_pressure(scene, p));
  const double t = ifpm_scene_time(scene), b = -8 * pi * pi / 100;
  double difference = 0, exact_sum = 0, largest = 0, largest_exact = 0, p_mean = 0, pe_mean = 0;
  double *pe = malloc(n * sizeof *pe);
  assert_non_null(pe);
  for (size_t i = 0; i < n; ++i) {
    const double X = x[2 * i], Y = x[2 * i + 1];
    const double u = -exp(b * t) * cos(2 * pi * X) * sin(2 * pi * Y), w = exp(b * t) * sin(2 * pi * X) * cos(2 * pi * Y);
    const double speed = hypot(v[2 * i], v[2 * i + 1]), exact = hypot(u, w);
    difference += fabs(speed - exact), exact_sum += exact;
    largest = fmax(largest, speed), largest_exact = fmax(largest_exact, exact);
    pe[i] = -exp(2 * b * t) * (cos(4 * pi * X) + cos(4 * pi * Y)) / 4;
    p_mean += p[i] / n, pe_mean += pe[i] / n;
  }
  double p_difference = 0, pe_largest = 0;
  for (size_t i = 0; i < n; ++i) {
    p_difference += fabs((p[i] - p_mean) - (pe[i] - pe_mean));
    pe_largest = fmax(pe_largest, fabs(pe[i]));
  }
  free(x), free(v), free(p), free(pe);
  return (struct flow_errors){difference / exact_sum, fabs(largest - largest_exact) / largest_exact,
                              p_difference / n / pe_largest};
}

static int all_finite(const ifpm_scene *scene) {
  const size_t n = ifpm_scene_size(scene), dim = ifpm_scene_dim(scene);
  double *v = malloc(n * dim * sizeof *v), *rho = malloc(n * sizeof *rho);
  assert_non_null(v), assert_non_null(rho);
  IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v));
  IFPM_ASSERT_OK(ifpm_scene_get_density(scene, rho));
  int finite = 1;
  for (size_t i = 0; i < n * dim; ++i) finite = finite && isfinite(v[i]);
  for (size_t i = 0; i < n; ++i) finite = finite && isfinite(rho[i]) && rho[i] > 0;
  free(v), free(rho);
  return finite;
}

/* ---- Taylor–Green ------------------------------------------------------------------------ */

static void taylor_green_fpm_converges(void **state) {
  (void)state;
  double l1[2];
  const char *sizes[2] = {"16 16", "32 32"};
  for (int k = 0; k < 2; ++k) {
    ifpm_scene *scene = taylor_green("particles.n", sizes[k], "time.t_end", "0.5", NULL);
    IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
    IFPM_ASSERT_NEAR(ifpm_scene_time(scene), 0.5, 0);
    const struct flow_errors e = taylor_green_errors(scene);
    l1[k] = e.l1_velocity;
    IFPM_ASSERT_BELOW(e.linf_velocity, 2 * l1[k] + 1e-3);
    ifpm_scene_free(scene);
  }
  /* The shipped extrapolated Laplacian: at t = 0.5 the error is the start's transient, which
     falls faster than second order; the Hessian's trace alone gives 0.0072 and 0.0018 here and
     grows with time (doc/scenes.md). */
  IFPM_ASSERT_BELOW(l1[0], 0.035);  /* measured 0.0175 */
  IFPM_ASSERT_BELOW(l1[1], 0.008);  /* measured 0.0038 */
  IFPM_ASSERT_BELOW(l1[1], 0.35 * l1[0]);  /* measured 0.22 */
}

/* To t = 2 at 32 x 32 the extrapolated Laplacian leaves about a third of the trace's error:
   the vortex no longer decays too slowly. */
static void extrapolated_laplacian_removes_the_slow_decay(void **state) {
  (void)state;
  double l1[2];
  const char *laplacians[2] = {"hessian_trace", "extrapolated"};
  for (int k = 0; k < 2; ++k) {
    ifpm_scene *scene = taylor_green("particles.n", "32 32", "scene.laplacian", laplacians[k], NULL);
    IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
    assert_string_equal(ifpm_scene_laplacian(scene), laplacians[k]);
    l1[k] = taylor_green_errors(scene).l1_velocity;
    ifpm_scene_free(scene);
  }
  IFPM_ASSERT_BELOW(l1[1], 0.5 * l1[0]);  /* measured 0.0059 against 0.0161 */
  IFPM_ASSERT_BELOW(l1[1], 0.012);
}

static void taylor_green_sph_stays_finite(void **state) {
  (void)state;
  ifpm_scene *scene = taylor_green("particles.n", "16 16", "time.t_end", "0.5", "scene.method", "sph",
                                   "scene.laplacian", "auto", NULL);
  IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
  assert_true(all_finite(scene));
  const struct flow_errors e = taylor_green_errors(scene);
  IFPM_ASSERT_BELOW(e.l1_velocity, 0.2); /* measured 0.085 */
  ifpm_scene_free(scene);
}

/* ---- the work follows the effects -------------------------------------------------------- */

static void flow_counts_follow_the_effects(void **state) {
  (void)state;
  const size_t steps = 5, dim = 2;
  struct {
    const char *integrator;
    size_t evaluations;  /* approximator builds for 5 steps: the start's, then the stages' */
  } cases[] = {{"verlet", steps + 1}, {"euler", steps}, {"rk2", 2 * steps}, {"rk4", 4 * steps}};
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
    ifpm_scene *scene = taylor_green("particles.n", "12 12", "time.dt", "0.001", "time.t_end", "0.005",
                                     "time.integrator", cases[c].integrator, "scene.laplacian", "hessian_trace",
                                     NULL);
    IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
    assert_int_equal(ifpm_scene_steps_taken(scene), steps);
    ifpm_scene_counts counts;
    IFPM_ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
    const size_t e = cases[c].evaluations;
    assert_int_equal(counts.approximator_builds, e);
    assert_int_equal(counts.rhs_evaluations, e);
    /* per stage: v's dim components (the divergence), p, and rho for shifting's ALE term */
    assert_int_equal(counts.gradient_applications, (dim + 2) * e);
    /* viscosity's dim components and the density diffusion's rho, by the Hessian's trace */
    assert_int_equal(counts.laplacian_applications, (dim + 1) * e);
    assert_int_equal(counts.laplacian_stencil_builds, 0);
    assert_int_equal(counts.stencil_applications, 0);
    assert_int_equal(counts.source_evaluations, 0);
    assert_int_equal(counts.boundary_impositions, 0);
    size_t evaluations = 0, gradients = 0, laplacians = 0;
    for (int effect = IFPM_SCENE_PRESSURE; effect <= IFPM_SCENE_SHIFTING; ++effect) {
      IFPM_ASSERT_OK(ifpm_scene_effect_evaluations(scene, effect, &evaluations));
      assert_int_equal(evaluations, effect == IFPM_SCENE_BODY_FORCE ? 0 : e);
    }
    IFPM_ASSERT_OK(ifpm_scene_effect_stats(scene, IFPM_SCENE_VISCOSITY, &gradients, &laplacians, NULL));
    assert_int_equal(gradients, 0), assert_int_equal(laplacians, dim * e);
    IFPM_ASSERT_OK(ifpm_scene_effect_stats(scene, IFPM_SCENE_PRESSURE, &gradients, &laplacians, NULL));
    assert_int_equal(gradients, e), assert_int_equal(laplacians, 0);
    ifpm_scene_free(scene);
  }

  /* The extrapolated Laplacian adds div(grad v): the gradients of v's dim^2 gradient components
     at every evaluation, and its calibration at the start (one Laplacian, 1 + dim gradients). */
  {
    ifpm_scene *scene = taylor_green("particles.n", "12 12", "time.dt", "0.001", "time.t_end", "0.005", NULL);
    IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
    ifpm_scene_counts counts;
    IFPM_ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
    const size_t e = steps + 1;
    assert_int_equal(counts.approximator_builds, e);
    assert_int_equal(counts.gradient_applications, (dim + 2 + dim * dim) * e + 1 + dim);
    assert_int_equal(counts.laplacian_applications, (dim + 1) * e + 1);
    size_t gradients = 0;
    IFPM_ASSERT_OK(ifpm_scene_effect_stats(scene, IFPM_SCENE_VISCOSITY, &gradients, NULL, NULL));
    assert_int_equal(gradients, dim * dim * e);
    ifpm_scene_free(scene);
  }

  /* Without viscosity and density diffusion no Laplacian is taken and FPM stays at order 1. */
  ifpm_scene *scene = taylor_green("particles.n", "12 12", "time.dt", "0.001", "time.t_end", "0.005",
                                   "effects.viscosity", "", "effects.density_diffusion", "",
                                   "effects.shifting", "", NULL);
  IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
  ifpm_scene_counts counts;
  IFPM_ASSERT_OK(ifpm_scene_operation_counts(scene, &counts));
  assert_int_equal(counts.laplacian_applications, 0);
  assert_int_equal(counts.gradient_applications, (dim + 1) * (steps + 1));
  assert_string_equal(ifpm_scene_laplacian(scene), "");
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_PRESSURE), 1);
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_VISCOSITY), 0);
  assert_int_equal(ifpm_scene_has_effect(scene, IFPM_SCENE_DIFFUSION), 0);
  ifpm_scene_free(scene);
}

/* ---- exact cases ------------------------------------------------------------------------- */

static const char *at_rest =
    "[scene]\ndim = 2\nmethod = %s\n"
    "[particles]\nlayout = grid\nn = 8 8\nlo = 0 0\nhi = 1 1\nperiodic = x y\n"
    "[flow]\ndensity = 2\nsound_speed = 10\nu = 0.25\nv = 0\n"
    "[effects]\nbody_force = 0.5 -1\npressure = linear\n"
    "[time]\nt_end = 0.3\ndt = 0.01\n";

static void uniform_acceleration_is_exact(void **state) {
  (void)state;
  for (int m = 0; m < 3; ++m) {
    const char *method = (const char *[]){"sph", "fpm", "ifpm"}[m];
    char text[512];
    snprintf(text, sizeof text, at_rest, method);
    ifpm_scene *scene = ifpm_scene_load_string(text, "at_rest.ini");
    assert_non_null(scene);
    IFPM_ASSERT_OK(ifpm_scene_start(scene));
    double x0[128], x[128], v[128], rho[64], p[64];
    IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x0));
    IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
    IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x));
    IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v));
    IFPM_ASSERT_OK(ifpm_scene_get_density(scene, rho));
    IFPM_ASSERT_OK(ifpm_scene_get_pressure(scene, p));
    const double t = 0.3, f[2] = {0.5, -1}, v0[2] = {0.25, 0};
    for (size_t i = 0; i < 64; ++i) {
      for (int d = 0; d < 2; ++d) {
        IFPM_ASSERT_NEAR(v[2 * i + d], v0[d] + f[d] * t, 1e-12);
        /* x0 + v0 t + f t^2 / 2, wrapped into [0, 1) */
        const double moved = x0[2 * i + d] + v0[d] * t + 0.5 * f[d] * t * t;
        IFPM_ASSERT_NEAR(x[2 * i + d], moved - floor(moved), 1e-12);
      }
      IFPM_ASSERT_NEAR(rho[i], 2, 1e-12);
      IFPM_ASSERT_NEAR(p[i], 0, 1e-9);
    }
    ifpm_scene_free(scene);
  }
}

static void periodic_grid_and_jitter(void **state) {
  (void)state;
  ifpm_scene *scene = taylor_green("particles.n", "10 10", "time.t_end", "0.001", NULL);
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  double x[200], jittered[200], again[200];
  IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x));
  for (size_t i = 0; i < 100; ++i) {
    IFPM_ASSERT_NEAR(x[2 * i], (i % 10 + 0.5) / 10, 1e-15);  /* x runs fastest, cell-centred */
    IFPM_ASSERT_NEAR(x[2 * i + 1], (i / 10 + 0.5) / 10, 1e-15);
  }
  ifpm_scene_free(scene);
  for (int k = 0; k < 2; ++k) {
    scene = taylor_green("particles.n", "10 10", "time.t_end", "0.001", "particles.jitter", "0.2", NULL);
    IFPM_ASSERT_OK(ifpm_scene_start(scene));
    IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, k == 0 ? jittered : again));
    ifpm_scene_free(scene);
  }
  double largest = 0;
  for (size_t i = 0; i < 100; ++i) {
    double dx = jittered[2 * i] - x[2 * i], dy = jittered[2 * i + 1] - x[2 * i + 1];
    dx -= round(dx), dy -= round(dy);  /* across the periodic faces */
    largest = fmax(largest, hypot(dx, dy));
    for (int d = 0; d < 2; ++d) assert_true(jittered[2 * i + d] >= 0 && jittered[2 * i + d] < 1);
  }
  IFPM_ASSERT_BELOW(largest, 0.2 * 0.1 + 1e-15);
  assert_true(largest > 0.1 * 0.1);  /* the offsets fill the disc: 100 draws reach its outer half */
  assert_memory_equal(jittered, again, sizeof jittered);  /* seeded */
}

static void csv_columns_agree_with_the_getters(void **state) {
  (void)state;
  char csv[] = "/tmp/ifpm_flow_XXXXXX";
  const int fd = mkstemp(csv);
  assert_true(fd >= 0);
  close(fd);
  ifpm_scene *scene = taylor_green("particles.n", "12 12", "time.t_end", "0.05", "output.csv", csv,
                                   "output.every", "1000", NULL);
  IFPM_ASSERT_OK(ifpm_scene_run(scene, NULL, NULL));
  FILE *file = fopen(csv, "r");
  assert_non_null(file);
  char header[256], line[512], last[512] = "";
  assert_non_null(fgets(header, sizeof header, file));
  assert_string_equal(header, "step,t,kinetic_energy,max_speed,l1_velocity,linf_velocity,l1_pressure,"
                              "exact_kinetic_energy\n");
  int rows = 0;
  while (fgets(line, sizeof line, file)) strcpy(last, line), ++rows;
  fclose(file);
  unlink(csv);
  assert_int_equal(rows, 2);  /* step 0 and the last */
  size_t step = 0;
  double t, energy, speed, l1, linf, l1_p, exact_energy;
  assert_int_equal(sscanf(last, "%zu,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &step, &t, &energy, &speed, &l1, &linf, &l1_p,
                          &exact_energy), 8);
  assert_int_equal(step, ifpm_scene_steps_taken(scene));
  IFPM_ASSERT_NEAR(t, 0.05, 1e-12);
  const struct flow_errors e = taylor_green_errors(scene);
  IFPM_ASSERT_NEAR(l1, e.l1_velocity, 1e-6 * e.l1_velocity);
  IFPM_ASSERT_NEAR(linf, e.linf_velocity, 1e-6 * e.linf_velocity);
  IFPM_ASSERT_NEAR(l1_p, e.l1_pressure, 1e-6 * e.l1_pressure);
  double api_l1 = 0, api_linf = 0, api_l1_p = 0;
  IFPM_ASSERT_OK(ifpm_scene_flow_errors(scene, &api_l1, &api_linf, &api_l1_p));
  IFPM_ASSERT_NEAR(api_l1, e.l1_velocity, 1e-12);
  IFPM_ASSERT_NEAR(api_linf, e.linf_velocity, 1e-12);
  IFPM_ASSERT_NEAR(api_l1_p, e.l1_pressure, 1e-12);
  /* masses rho_i(0) V_i: the density starts at 1 + p / c0^2 on cells of 1/144 */
  const size_t n = 144;
  double x0[288], v[288], rho[144], largest = 0, kinetic = 0;
  IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v));
  ifpm_scene *start = taylor_green("particles.n", "12 12", NULL);
  IFPM_ASSERT_OK(ifpm_scene_start(start));
  IFPM_ASSERT_OK(ifpm_scene_get_positions(start, x0));
  IFPM_ASSERT_OK(ifpm_scene_get_density(start, rho));
  for (size_t i = 0; i < n; ++i) {
    const double p0 = -(cos(4 * pi * x0[2 * i]) + cos(4 * pi * x0[2 * i + 1])) / 4;
    IFPM_ASSERT_NEAR(rho[i], 1 + p0 / 100, 1e-15);
    const double speed2 = v[2 * i] * v[2 * i] + v[2 * i + 1] * v[2 * i + 1];
    kinetic += 0.5 * rho[i] / n * speed2, largest = fmax(largest, sqrt(speed2));
  }
  IFPM_ASSERT_NEAR(energy, kinetic, 1e-9 * kinetic);
  IFPM_ASSERT_NEAR(speed, largest, 1e-9 * largest);
  ifpm_scene_free(start);
  ifpm_scene_free(scene);
}

static void tait_pressure_starts_as_given(void **state) {
  (void)state;
  ifpm_scene *scene = taylor_green("particles.n", "12 12", "effects.pressure", "tait", "flow.background_pressure",
                                   "0.5", NULL);
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  double x[288], p[144], rho[144];
  IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x));
  IFPM_ASSERT_OK(ifpm_scene_get_pressure(scene, p));
  IFPM_ASSERT_OK(ifpm_scene_get_density(scene, rho));
  for (size_t i = 0; i < 144; ++i) {
    const double p0 = -(cos(4 * pi * x[2 * i]) + cos(4 * pi * x[2 * i + 1])) / 4;
    IFPM_ASSERT_NEAR(p[i], p0, 1e-12);
    /* p = rho0 c0^2 / 7 ((rho / rho0)^7 - 1) + p_b */
    IFPM_ASSERT_NEAR(rho[i], pow(1 + 7 * (p0 - 0.5) / 100, 1.0 / 7), 1e-15);
  }
  ifpm_scene_free(scene);
}

/* ---- failures ---------------------------------------------------------------------------- */

static void failed_step_changes_nothing(void **state) {
  (void)state;
  ifpm_scene *scene = taylor_green("particles.n", "12 12", "time.dt", "0.05", "time.t_end", "1", NULL);
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  double v0[288], rho0[144], x0[288], v[288], rho[144], x[288];
  ifpm_scene_counts before, after;
  int status = IFPM_SUCCESS;
  size_t good_steps = 0;
  for (; good_steps < 20 && (status = ifpm_scene_step(scene)) == IFPM_SUCCESS; ++good_steps) {
    IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v0));
    IFPM_ASSERT_OK(ifpm_scene_get_density(scene, rho0));
    IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x0));
    IFPM_ASSERT_OK(ifpm_scene_operation_counts(scene, &before));
  }
  assert_int_equal(status, IFPM_EDOM);  /* dt is 14 times the acoustic limit */
  assert_non_null(strstr(ifpm_last_error(), "taylor_green.ini: at t = "));
  assert_true(good_steps > 0);
  for (int again = 0; again < 2; ++again) {
    assert_int_equal(ifpm_scene_steps_taken(scene), good_steps);
    IFPM_ASSERT_OK(ifpm_scene_get_velocity(scene, v));
    IFPM_ASSERT_OK(ifpm_scene_get_density(scene, rho));
    IFPM_ASSERT_OK(ifpm_scene_get_positions(scene, x));
    IFPM_ASSERT_OK(ifpm_scene_operation_counts(scene, &after));
    assert_memory_equal(v, v0, sizeof v), assert_memory_equal(rho, rho0, sizeof rho);
    assert_memory_equal(x, x0, sizeof x), assert_memory_equal(&after, &before, sizeof after);
    assert_int_equal(ifpm_scene_step(scene), IFPM_EDOM);
  }
  ifpm_scene_free(scene);
}

static void leaving_the_box_fails(void **state) {
  (void)state;
  ifpm_scene *scene = ifpm_scene_load_string(
      "[scene]\ndim = 2\nmethod = fpm\n"
      "[particles]\nlayout = grid\nn = 8 8\nlo = 0 0\nhi = 1 1\nperiodic = x\n"
      "[flow]\ndensity = 1\nsound_speed = 10\nu = 0\nv = 1\n"
      "[effects]\nbody_force = 0 0\n[time]\nt_end = 1\ndt = 0.01\n",
      "drift.ini");
  assert_non_null(scene);
  assert_int_equal(ifpm_scene_run(scene, NULL, NULL), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "left the box along y"));
  /* a grid axis that is not periodic has particles on both faces: the top row leaves at once */
  assert_int_equal(ifpm_scene_steps_taken(scene), 0);
  IFPM_ASSERT_NEAR(ifpm_scene_time(scene), 0, 0);
  ifpm_scene_free(scene);
}

static void malformed_flows_are_refused(void **state) {
  (void)state;
  const char *base_scene = "[scene]\ndim = 2\nmethod = fpm\n"
                           "[particles]\nlayout = grid\nn = 8 8\nlo = 0 0\nhi = 1 1\nperiodic = x y\n";
  struct {
    const char *rest, *message;
  } cases[] = {
      {"[flow]\ndensity = 1\nsound_speed = 10\nu = 0\nv = 0\n[effects]\n[time]\nt_end = 1\n",
       "a flow without any effect"},
      {"[flow]\ndensity = 1\nsound_speed = 10\nu = 0\nv = 0\n[effects]\nviscosity = -1\n[time]\nt_end = 1\n",
       "[effects] viscosity: must be >= 0"},
      {"[flow]\ndensity = 1\nsound_speed = 0\nu = 0\nv = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n",
       "[flow] sound_speed: must be > 0"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n",
       "[flow] v: required key is missing"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\nw = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n",
       "[flow] w: a velocity component beyond dim = 2"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\ndiffusion = 1\n[time]\nt_end = 1\n",
       "[effects] diffusion: a field scene's effect"},
      {"[field]\ninitial = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n",
       "[effects] viscosity: a flow's effect"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[field]\ninitial = 0\n[effects]\nviscosity = 1\n"
       "[time]\nt_end = 1\n",
       "[field] initial: a flow carries velocity"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\nbody_force = 1\n[time]\nt_end = 1\n",
       "[effects] body_force: expected 2 numbers"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n"
       "integrator = leapfrog\n",
       "[time] integrator: unknown value 'leapfrog' (euler, rk2, rk4, verlet)"},
      {"[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\nviscosity = 1\n[time]\nt_end = 1\n"
       "[output]\nexact = 0\n",
       "[output] exact: a flow's exact solution is given in [exact]"},
  };
  char text[1024];
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
    snprintf(text, sizeof text, "%s%s", base_scene, cases[c].rest);
    ifpm_scene *scene = ifpm_scene_load_string(text, "bad.ini");
    if (scene) fail_msg("case %zu was accepted", c);
    assert_int_equal(ifpm_last_errno(), IFPM_EINVAL);
    if (!strstr(ifpm_last_error(), cases[c].message))
      fail_msg("case %zu: '%s' does not say '%s'", c, ifpm_last_error(), cases[c].message);
  }
  /* the extrapolated Laplacian calibrates on the periodic box's lowest mode */
  ifpm_scene *scene = ifpm_scene_load_string("[scene]\ndim = 2\nmethod = fpm\nlaplacian = extrapolated\n"
                                 "[particles]\nlayout = grid\nn = 8 8\nlo = 0 0\nhi = 1 1\nperiodic = x\n"
                                 "[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\nviscosity = 1\n"
                                 "[time]\nt_end = 1\n",
                                 "half_periodic.ini");
  assert_null(scene);
  assert_non_null(strstr(ifpm_last_error(), "[scene] laplacian: extrapolated needs every axis periodic"));
  scene = taylor_green("particles.n", "12 12", NULL);
  assert_int_equal(ifpm_scene_set(scene, "scene.method", "sph"), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "sph has no order-2 Hessian"));
  ifpm_scene_free(scene);
  /* a field scene refuses verlet and periodic boxes */
  scene = ifpm_scene_load_string(
      "[scene]\ndim = 1\nmethod = fpm\n[particles]\nlayout = grid\nn = 9\nlo = 0\nhi = 1\n"
      "[field]\ninitial = x\n[effects]\ndiffusion = 1\n[time]\nt_end = 1\nintegrator = verlet\n",
      "field.ini");
  assert_null(scene);
  assert_non_null(strstr(ifpm_last_error(), "unknown value 'verlet' (euler, rk2, rk4)"));
  /* a box too small for the support: refused at the start, naming the axis */
  scene = taylor_green("particles.n", "3 3", NULL);
  assert_int_equal(ifpm_scene_start(scene), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_started(scene), 0);
  assert_non_null(strstr(ifpm_last_error(), "axis"));
  ifpm_scene_free(scene);
  /* the flow errors need the [exact] expressions they are asked for */
  scene = ifpm_scene_load_string("[scene]\ndim = 2\nmethod = fpm\n"
                                 "[particles]\nlayout = grid\nn = 8 8\nlo = 0 0\nhi = 1 1\nperiodic = x y\n"
                                 "[flow]\ndensity = 1\nsound_speed = 1\nu = 0\nv = 0\n[effects]\nviscosity = 1\n"
                                 "[exact]\nu = 0\nv = 0\n[time]\nt_end = 1\n",
                                 "no_pressure.ini");
  assert_non_null(scene);
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  double l1 = -1, l1_p = -1;
  IFPM_ASSERT_OK(ifpm_scene_flow_errors(scene, &l1, NULL, NULL));
  IFPM_ASSERT_NEAR(l1, 0, 0);  /* at rest, exactly: absolute */
  assert_int_equal(ifpm_scene_flow_errors(scene, &l1, NULL, &l1_p), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "gives no [exact] p"));
  IFPM_ASSERT_NEAR(l1_p, -1, 0);
  ifpm_scene_free(scene);
  /* the getters of a flow refuse a field scene, and a field's a flow */
  char path[512];
  snprintf(path, sizeof path, "%s/heat2d.ini", IFPM_SCENES_DIR);
  scene = ifpm_scene_load_file(path);
  IFPM_ASSERT_OK(ifpm_scene_set(scene, "output.vtk", ""));
  IFPM_ASSERT_OK(ifpm_scene_set(scene, "output.csv", ""));
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  double *values = calloc(2 * ifpm_scene_size(scene), sizeof *values);
  assert_int_equal(ifpm_scene_get_velocity(scene, values), IFPM_EINVAL);
  assert_int_equal(ifpm_scene_get_density(scene, values), IFPM_EINVAL);
  assert_int_equal(values[0], 0);
  ifpm_scene_free(scene);
  scene = taylor_green("particles.n", "12 12", NULL);
  IFPM_ASSERT_OK(ifpm_scene_start(scene));
  assert_int_equal(ifpm_scene_get_field(scene, values), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "is a flow"));
  free(values);
  ifpm_scene_free(scene);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(taylor_green_fpm_converges),
      cmocka_unit_test(extrapolated_laplacian_removes_the_slow_decay),
      cmocka_unit_test(taylor_green_sph_stays_finite),
      cmocka_unit_test(flow_counts_follow_the_effects),
      cmocka_unit_test(uniform_acceleration_is_exact),
      cmocka_unit_test(periodic_grid_and_jitter),
      cmocka_unit_test(csv_columns_agree_with_the_getters),
      cmocka_unit_test(tait_pressure_starts_as_given),
      cmocka_unit_test(failed_step_changes_nothing),
      cmocka_unit_test(leaving_the_box_fails),
      cmocka_unit_test(malformed_flows_are_refused),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
