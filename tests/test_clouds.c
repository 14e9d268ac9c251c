/* Realistic point clouds: the nodes of a graded triangle mesh (a plate with a hole, spacing
   0.0016 at the hole to 0.041 at the outer edges, tests/data/plate_with_hole.nodes, made by
   tools/make_graded_cloud.sh) and clustered random clouds (dense clusters, a hole, a sparse
   background; 2D and 3D). The helpers at the top (loader, generator, error norms) serve any
   method's cloud tests.

   usage: test_clouds NODES_FILE   (meson passes tests/data/plate_with_hole.nodes) */
#include "ifpm_test.h"

/* ---- Helpers for cloud tests ------------------------------------------------------------ */

/* A point cloud, point-major positions (x[i*dim + d]). */
typedef struct {
  size_t dim, n;
  double *x;
} cloud;

static void cloud_free(cloud *c) {
  free(c->x);
  c->x = NULL;
}

/* Reads a .nodes file: the node count, then "x y" per node (2D). Fails the test on any
   malformed or missing content. */
static cloud cloud_load_nodes(const char *path) {
  cloud c = {2, 0, NULL};
  FILE *in = fopen(path, "r");
  if (!in) fail_msg("cannot open %s", path);
  if (fscanf(in, "%zu", &c.n) != 1 || c.n == 0) fail_msg("%s: no node count on the first line", path);
  c.x = malloc(c.n * 2 * sizeof *c.x);
  assert_non_null(c.x);
  for (size_t i = 0; i < c.n; ++i)
    if (fscanf(in, "%lf %lf", &c.x[2 * i], &c.x[2 * i + 1]) != 2)
      fail_msg("%s: node %zu unreadable", path, i);
  double extra;
  if (fscanf(in, "%lf", &extra) == 1) fail_msg("%s: more than %zu nodes", path, c.n);
  fclose(in);
  return c;
}

/* A 64-bit linear congruential generator (Knuth's MMIX constants), top 53 bits in [0, 1). */
static double cloud_lcg_uniform(uint64_t *state) {
  *state = *state * 6364136223846793005ull + 1442695040888963407ull;
  return (double)(*state >> 11) * 0x1.0p-53;
}

/* A clustered random cloud in the unit square or cube, the same for a seed on every platform:
   a sparse uniform background (a quarter of the n points), then four clusters (uniform in balls
   of radius 0.04 .. 0.1) holding the rest, about 100 times denser than the background; no point
   lies within 0.15 of the hole's centre (0.7, 0.3, 0.5), which leaves a hole with the clusters'
   edges and the background around it. */
static cloud cloud_clustered(size_t dim, size_t n, uint64_t seed) {
  static const double centre[4][3] = {
      {0.25, 0.25, 0.3}, {0.3, 0.75, 0.6}, {0.75, 0.7, 0.4}, {0.55, 0.45, 0.75}};
  static const double radius[4] = {0.06, 0.1, 0.04, 0.08};
  static const double hole[3] = {0.7, 0.3, 0.5}, hole_radius = 0.15;
  cloud c = {dim, n, malloc(n * dim * sizeof(double))};
  assert_non_null(c.x);
  for (size_t i = 0; i < n;) {
    double *p = &c.x[i * dim];
    if (i < n / 4) {
      for (size_t d = 0; d < dim; ++d) p[d] = cloud_lcg_uniform(&seed);
    } else { /* uniform in the ball by rejection from its cube */
      const size_t k = i % 4;
      double r2;
      do {
        r2 = 0;
        for (size_t d = 0; d < dim; ++d) {
          const double o = (2 * cloud_lcg_uniform(&seed) - 1) * radius[k];
          p[d] = centre[k][d] + o;
          r2 += o * o;
        }
      } while (r2 > radius[k] * radius[k]);
    }
    double h2 = 0;
    for (size_t d = 0; d < dim; ++d) h2 += (p[d] - hole[d]) * (p[d] - hole[d]);
    if (h2 >= hole_radius * hole_radius) ++i; /* otherwise drawn again */
  }
  return c;
}

/* Euclidean norms |approx_i - exact_i| of per-particle gradients (n x dim): their root mean
   square over the particles and their maximum (and where). */
typedef struct {
  double rms, max;
  size_t argmax;
} cloud_errors;

static cloud_errors cloud_gradient_errors(size_t dim, size_t n, const double *approx, const double *exact) {
  cloud_errors e = {0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (size_t d = 0; d < dim; ++d)
      sum += (approx[i * dim + d] - exact[i * dim + d]) * (approx[i * dim + d] - exact[i * dim + d]);
    e.rms += sum;
    if (sqrt(sum) > e.max) e.max = sqrt(sum), e.argmax = i;
  }
  e.rms = sqrt(e.rms / (double)n);
  return e;
}

/* The smooth field of the accuracy cases, f = sin 3x cos 2y (cos z in 3D), and its gradient. */
static void cloud_smooth_field(const cloud *c, double *f, double *grad) {
  for (size_t i = 0; i < c->n; ++i) {
    const double *p = &c->x[i * c->dim];
    const double z = c->dim == 3 ? cos(p[2]) : 1.0, dz = c->dim == 3 ? -sin(p[2]) : 0.0;
    f[i] = sin(3 * p[0]) * cos(2 * p[1]) * z;
    grad[i * c->dim] = 3 * cos(3 * p[0]) * cos(2 * p[1]) * z;
    grad[i * c->dim + 1] = -2 * sin(3 * p[0]) * sin(2 * p[1]) * z;
    if (c->dim == 3) grad[i * c->dim + 2] = sin(3 * p[0]) * cos(2 * p[1]) * dz;
  }
}

/* Applies an approximator initialised on the cloud to f: value (n), grad (n x dim), flags (n). */
static void cloud_apply(const char *method, const ifpm_kernel *kernel, const cloud *c, const double *f,
                        double *value, double *grad, unsigned *flags) {
  ifpm_particles *p = test_particles(c->dim, c->n, c->x, 0);
  ifpm_approx *a = test_approx(method, kernel, p);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* Every value and gradient component finite, and no flag but STENCIL_REPAIRED (a full-order
   answer); returns how many carry that flag. */
static size_t cloud_assert_finite_full_order(const cloud *c, const double *value, const double *grad,
                                             const unsigned *flags) {
  size_t repaired = 0;
  for (size_t i = 0; i < c->n; ++i) {
    if (!isfinite(value[i])) fail_msg("value[%zu] = %g", i, value[i]);
    for (size_t d = 0; d < c->dim; ++d)
      if (!isfinite(grad[i * c->dim + d])) fail_msg("grad[%zu][%zu] = %g", i, d, grad[i * c->dim + d]);
    if (flags[i] & ~(unsigned)IFPM_FLAG_STENCIL_REPAIRED) fail_msg("particle %zu: flags %#x", i, flags[i]);
    repaired += flags[i] == IFPM_FLAG_STENCIL_REPAIRED;
  }
  return repaired;
}

/* A linear field, f = 1.5 + 2x - 3y (+ 0.5z), reproduced on every particle to rel_tol of
   |f| (at least 1) in the value and of the slope's norm in the gradient. */
static void cloud_assert_linear_exact(const char *method, const ifpm_kernel *kernel, const cloud *c,
                                      double rel_tol) {
  static const double slope[3] = {2.0, -3.0, 0.5};
  double *f = malloc(c->n * sizeof *f), *value = malloc(c->n * sizeof *value);
  double *grad = malloc(c->n * c->dim * sizeof *grad);
  unsigned *flags = malloc(c->n * sizeof *flags);
  assert_non_null(f), assert_non_null(value), assert_non_null(grad), assert_non_null(flags);
  double slope_norm = 0;
  for (size_t d = 0; d < c->dim; ++d) slope_norm += slope[d] * slope[d];
  slope_norm = sqrt(slope_norm);
  for (size_t i = 0; i < c->n; ++i) {
    f[i] = 1.5;
    for (size_t d = 0; d < c->dim; ++d) f[i] += slope[d] * c->x[i * c->dim + d];
  }
  cloud_apply(method, kernel, c, f, value, grad, flags);
  for (size_t i = 0; i < c->n; ++i) {
    IFPM_ASSERT_REL(value[i], f[i], rel_tol, 1.0);
    for (size_t d = 0; d < c->dim; ++d)
      IFPM_ASSERT_NEAR(grad[i * c->dim + d], slope[d], rel_tol * slope_norm);
  }
  free(f), free(value), free(grad), free(flags);
}

/* ---- IFPM ------------------------------------------------------------------------------- */

static const char *nodes_path;

/* IFPM at its defaults on the graded nodes, f = sin 3x cos 2y. Measured (2026-12-15): gradient
   error rms 0.01167, max 0.2970 at the corners (1, 1) and (0, 1), where every fit through other
   particles lies in one quadrant and the cross derivative f_xy = -6 cos 3x sin 2y (5.5 there)
   enters the gradient times the spacing 0.04; at every other node at most 0.1190. With the
   nearest three alone (the stencil before the truncation-length search, ifpm_order_one.cpp) it was rms
   0.0493, max 0.623. 19 stencils repaired (cond > STENCIL_COND), no other flag. */
static void test_ifpm_graded_nodes_gradient(void **state) {
  (void)state;
  cloud c = cloud_load_nodes(nodes_path);
  assert_int_equal(c.n, 5270);
  double *f = malloc(c.n * sizeof *f), *exact = malloc(c.n * 2 * sizeof *exact);
  double *value = malloc(c.n * sizeof *value), *grad = malloc(c.n * 2 * sizeof *grad);
  unsigned *flags = malloc(c.n * sizeof *flags);
  assert_non_null(f), assert_non_null(exact), assert_non_null(value), assert_non_null(grad),
      assert_non_null(flags);
  cloud_smooth_field(&c, f, exact);
  cloud_apply("ifpm", NULL, &c, f, value, grad, flags);
  const size_t repaired = cloud_assert_finite_full_order(&c, value, grad, flags);
  IFPM_ASSERT_AT_MOST(repaired, c.n / 200); /* measured 19 (0.36%) */

  const cloud_errors all = cloud_gradient_errors(2, c.n, grad, exact);
  print_message("graded nodes: gradient error rms %.4g, max %.4g at (%g, %g), %zu repaired\n", all.rms,
                all.max, c.x[2 * all.argmax], c.x[2 * all.argmax + 1], repaired);
  assert_true(all.rms <= 0.013);
  assert_true(all.max <= 0.3);
  /* Away from the four corners of the plate. */
  double away_from_corners = 0;
  for (size_t i = 0; i < c.n; ++i) {
    const double *p = &c.x[2 * i];
    const int corner = (p[0] == 0 || p[0] == 1) && (p[1] == 0 || p[1] == 1);
    const double e = hypot(grad[2 * i] - exact[2 * i], grad[2 * i + 1] - exact[2 * i + 1]);
    if (!corner && e > away_from_corners) away_from_corners = e;
  }
  print_message("graded nodes: max %.4g away from the corners\n", away_from_corners);
  assert_true(away_from_corners <= 0.13);
  free(f), free(exact), free(value), free(grad), free(flags);
  cloud_free(&c);
}

static void test_ifpm_graded_nodes_linear_exact(void **state) {
  (void)state;
  cloud c = cloud_load_nodes(nodes_path);
  cloud_assert_linear_exact("ifpm", NULL, &c, 1e-10);
  cloud_free(&c);
}

/* The clustered clouds: every output finite and of full order (STENCIL_REPAIRED at most), and
   the gradient of the smooth field. Measured (2026-12-15): 2D, 6000 points: 343 repaired (5.7%),
   rms 0.02073, max 0.2394; 3D, 8000 points: 754 repaired (9.4%), rms 0.05786, max 0.4598
   (the nearest set alone: rms 0.0600 and 0.211, max 1.62 and 6.16). */
static void clustered_full_order(size_t dim, size_t n, double max_repaired_share, double max_rms,
                                 double max_error) {
  cloud c = cloud_clustered(dim, n, 2026);
  double *f = malloc(n * sizeof *f), *exact = malloc(n * dim * sizeof *exact);
  double *value = malloc(n * sizeof *value), *grad = malloc(n * dim * sizeof *grad);
  unsigned *flags = malloc(n * sizeof *flags);
  assert_non_null(f), assert_non_null(exact), assert_non_null(value), assert_non_null(grad),
      assert_non_null(flags);
  cloud_smooth_field(&c, f, exact);
  cloud_apply("ifpm", NULL, &c, f, value, grad, flags);
  const size_t repaired = cloud_assert_finite_full_order(&c, value, grad, flags);
  const cloud_errors e = cloud_gradient_errors(dim, n, grad, exact);
  print_message("clustered %zuD, %zu points: %zu repaired, gradient error rms %.4g, max %.4g\n", dim, n,
                repaired, e.rms, e.max);
  IFPM_ASSERT_AT_MOST(repaired, (size_t)(max_repaired_share * (double)n));
  assert_true(e.rms <= max_rms);
  assert_true(e.max <= max_error);
  free(f), free(exact), free(value), free(grad), free(flags);
  cloud_free(&c);
}

static void test_ifpm_clustered_2d_full_order(void **state) {
  (void)state;
  clustered_full_order(2, 6000, 0.07, 0.025, 0.3);
}

static void test_ifpm_clustered_3d_full_order(void **state) {
  (void)state;
  clustered_full_order(3, 8000, 0.11, 0.07, 0.55);
}

static void test_ifpm_clustered_linear_exact(void **state) {
  (void)state;
  for (size_t dim = 2; dim <= 3; ++dim) {
    cloud c = cloud_clustered(dim, dim == 2 ? 6000 : 8000, 2026);
    cloud_assert_linear_exact("ifpm", NULL, &c, 1e-10);
    cloud_free(&c);
  }
}

/* ---- FPM and SPH: supports and volumes that fit the cloud -------------------------------- */

/* Each node's squared distance to its nearest other node (brute force: 5270 nodes). */
static double *cloud_nearest_squared(const cloud *c) {
  double *nearest = malloc(c->n * sizeof *nearest);
  assert_non_null(nearest);
  for (size_t i = 0; i < c->n; ++i) {
    nearest[i] = INFINITY;
    for (size_t j = 0; j < c->n; ++j) {
      if (j == i) continue;
      double r2 = 0;
      for (size_t d = 0; d < c->dim; ++d) {
        const double r = c->x[j * c->dim + d] - c->x[i * c->dim + d];
        r2 += r * r;
      }
      nearest[i] = fmin(nearest[i], r2);
    }
  }
  return nearest;
}

/* FPM on the graded nodes with automatic supports, f = sin 3x cos 2y. Measured: k = 7 (factor
   1.5, about 16 points per support), gradient rms 0.01173, max 0.1651 at the corner (1, 1),
   nothing flagged; k = 9 rms 0.01427, max 0.2208 (the corner's 9 nearest lie in a quarter
   plane, twice as far as inside). One h for all (1.2 x the mean nearest spacing) leaves 724
   nodes isolated without the repair (rms 0.711, max 18). */
static void test_fpm_graded_nodes_automatic_supports(void **state) {
  (void)state;
  cloud c = cloud_load_nodes(nodes_path);
  double *f = malloc(c.n * sizeof *f), *exact = malloc(c.n * 2 * sizeof *exact);
  double *value = malloc(c.n * sizeof *value), *grad = malloc(c.n * 2 * sizeof *grad);
  unsigned *flags = malloc(c.n * sizeof *flags);
  cloud_smooth_field(&c, f, exact);
  ifpm_particles *p = test_particles(2, c.n, c.x, 0);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.01); /* the shape only */
  const double neighbours[2] = {7, 9}, max_rms[2] = {0.013, 0.016}, max_error[2] = {0.18, 0.24};
  for (int choice = 0; choice < 2; ++choice) {
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 2, k);
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, neighbours[choice]));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    for (size_t i = 0; i < c.n; ++i)
      if (flags[i] & ~(unsigned)IFPM_FLAG_SUPPORT_WIDENED) fail_msg("node %zu: flags %#x", i, flags[i]);
    const cloud_errors e = cloud_gradient_errors(2, c.n, grad, exact);
    print_message("fpm, k = %g: gradient rms %.4g, max %.4g, %zu flagged\n", neighbours[choice], e.rms, e.max,
                  ifpm_approx_count_flagged(a));
    assert_true(e.rms <= max_rms[choice]);
    assert_true(e.max <= max_error[choice]);
    ifpm_approx_free(a);
  }
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(f), free(exact), free(value), free(grad), free(flags);
  cloud_free(&c);
}

/* Volumes from the number density on the graded nodes: finite and positive everywhere, and
   SPH's value with them more accurate than with each node's nearest spacing squared, with one
   h and with h_i = 1.2 x the nearest spacing. Measured value rms: one h 0.0338 (density) against
   0.613 (nearest spacing squared); own lengths 0.0303 against 0.0698. */
static void test_sph_graded_nodes_density_volumes(void **state) {
  (void)state;
  cloud c = cloud_load_nodes(nodes_path);
  double *f = malloc(c.n * sizeof *f), *exact = malloc(c.n * 2 * sizeof *exact);
  double *value = malloc(c.n * sizeof *value), *grad = malloc(c.n * 2 * sizeof *grad);
  double *nearest = cloud_nearest_squared(&c), *lengths = malloc(c.n * sizeof *lengths);
  cloud_smooth_field(&c, f, exact);
  double mean_spacing = 0;
  for (size_t i = 0; i < c.n; ++i) {
    lengths[i] = 1.2 * sqrt(nearest[i]);
    mean_spacing += sqrt(nearest[i]) / (double)c.n;
  }
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 * mean_spacing);
  const double bound[2] = {0.05, 0.045};
  for (int own = 0; own < 2; ++own) {
    double rms[2]; /* [nearest spacing squared, density] */
    for (int density = 0; density < 2; ++density) {
      ifpm_particles *p = test_particles(2, c.n, c.x, 0);
      if (own) IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
      if (density) {
        IFPM_ASSERT_OK(ifpm_particles_volumes_from_density(p, k));
        const double *v = ifpm_particles_volumes(p);
        for (size_t i = 0; i < c.n; ++i)
          if (!(isfinite(v[i]) && v[i] > 0)) fail_msg("node %zu: volume %g", i, v[i]);
      } else {
        IFPM_ASSERT_OK(ifpm_particles_set_volumes(p, nearest));
      }
      ifpm_approx *a = test_approx("sph", k, p);
      IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
      double sum = 0;
      for (size_t i = 0; i < c.n; ++i) sum += (value[i] - f[i]) * (value[i] - f[i]);
      rms[density] = sqrt(sum / (double)c.n);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
    }
    print_message("sph, %s: value rms %.4g with nearest spacing squared, %.4g with density volumes\n",
                  own ? "h_i = 1.2 nearest spacing" : "one h", rms[0], rms[1]);
    assert_true(rms[1] < rms[0]);
    assert_true(rms[1] <= bound[own]);
  }
  ifpm_kernel_free(k);
  free(f), free(exact), free(value), free(grad), free(nearest), free(lengths);
  cloud_free(&c);
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s NODES_FILE (tests/data/plate_with_hole.nodes)\n", argv[0]);
    return 2;
  }
  nodes_path = argv[1];
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ifpm_graded_nodes_gradient),
      cmocka_unit_test(test_ifpm_graded_nodes_linear_exact),
      cmocka_unit_test(test_ifpm_clustered_2d_full_order),
      cmocka_unit_test(test_ifpm_clustered_3d_full_order),
      cmocka_unit_test(test_ifpm_clustered_linear_exact),
      cmocka_unit_test(test_fpm_graded_nodes_automatic_supports),
      cmocka_unit_test(test_sph_graded_nodes_density_volumes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
