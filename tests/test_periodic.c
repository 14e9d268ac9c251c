/* Periodic domains (ifpm_particles_set_periodic): the argument checks, positions taken modulo
   the period, every row of a periodic lattice the same up to the particle's index (each method,
   1D to 3D, orders 1 and 2), fields that wrap converging across the faces as inside, targets
   and the Laplacians, and the refusal of a reach of half a period. */
#include "ifpm_test.h"

static const char *const methods[3] = {"sph", "fpm", "ifpm"};

/* The side^dim lattice of spacing 1/side on [0, 1)^dim (binary-exact for side a power of two,
   so that images land exactly on the lattice), the first axis fastest. */
static double *lattice(size_t dim, size_t side, size_t *n) {
  *n = 1;
  for (size_t d = 0; d < dim; ++d) *n *= side;
  double *x = malloc(*n * dim * sizeof *x);
  for (size_t i = 0; i < *n; ++i)
    for (size_t d = 0, rest = i; d < dim; ++d, rest /= side) x[i * dim + d] = (double)(rest % side) / (double)side;
  return x;
}

static ifpm_particles *periodic_particles(size_t dim, size_t n, const double *x, unsigned axes) {
  const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  ifpm_particles *p = test_particles(dim, n, x, pow(1.0 / pow((double)n, 1.0 / (double)dim), (double)dim));
  IFPM_ASSERT_OK(ifpm_particles_set_periodic(p, axes, lo, hi));
  return p;
}

/* IFPM_PARAM_SUPPORT_NEIGHBOURS of the kernel methods' approximators (0: fixed h). */
static double support_neighbours = 0;

static ifpm_approx *approx_on(const char *method, size_t dim, double h, int order, const ifpm_particles *p,
                              ifpm_kernel **k) {
  *k = strcmp(method, "ifpm") == 0 ? NULL : ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, *k);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, order));
  if (*k) IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, support_neighbours));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  return a;
}

static void test_arguments(void **state) {
  (void)state;
  const double x[4] = {0.25, 0.5, 1.75, -0.5}, lo[2] = {0, 0}, hi[2] = {1, 1}, bad_hi[2] = {1, 0};
  const double nan_lo[2] = {0, NAN};
  ifpm_particles *p = test_particles(2, 2, x, 1);
  assert_int_equal(ifpm_particles_set_periodic(NULL, 1, lo, hi), IFPM_EINVAL);
  assert_int_equal(ifpm_particles_set_periodic(p, 4, lo, hi), IFPM_EINVAL);
  if (!strstr(ifpm_last_error(), "at or above dim")) fail_msg("%s", ifpm_last_error());
  assert_int_equal(ifpm_particles_set_periodic(p, 3, lo, bad_hi), IFPM_EINVAL);
  if (!strstr(ifpm_last_error(), "axis 1")) fail_msg("%s", ifpm_last_error());
  assert_int_equal(ifpm_particles_set_periodic(p, 2, nan_lo, hi), IFPM_EINVAL);
  if (!strstr(ifpm_last_error(), "axis 1")) fail_msg("%s", ifpm_last_error());
  assert_int_equal(ifpm_particles_set_periodic(p, 1, NULL, hi), IFPM_EINVAL);
  /* nothing changed by the failures */
  assert_int_equal(ifpm_particles_periodic(p, NULL, NULL), 0u);
  assert_memory_equal(ifpm_particles_positions(p), x, sizeof x);
  /* bad_hi's axis 1 is ignored when only axis 0 is periodic; positions wrap on axis 0 only */
  IFPM_ASSERT_OK(ifpm_particles_set_periodic(p, 1, lo, bad_hi));
  double got_lo[2], got_hi[2];
  assert_int_equal(ifpm_particles_periodic(p, got_lo, got_hi), 1u);
  IFPM_ASSERT_NEAR(got_lo[0], 0, 0);
  IFPM_ASSERT_NEAR(got_hi[0], 1, 0);
  IFPM_ASSERT_NEAR(got_hi[1], 0, 0);
  const double *wrapped = ifpm_particles_positions(p);
  IFPM_ASSERT_NEAR(wrapped[0], 0.25, 0);
  IFPM_ASSERT_NEAR(wrapped[1], 0.5, 0);
  IFPM_ASSERT_NEAR(wrapped[2], 0.75, 0);
  IFPM_ASSERT_NEAR(wrapped[3], -0.5, 0);
  /* positions copied later are wrapped too; axes = 0 removes periodicity, NULL bounds allowed */
  const double later[4] = {-0.25, 3, 2.0, 7};
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, later));
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[0], 0.75, 0);
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[2], 0.0, 0);
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[3], 7, 0);
  IFPM_ASSERT_OK(ifpm_particles_set_periodic(p, 0, NULL, NULL));
  assert_int_equal(ifpm_particles_periodic(p, NULL, NULL), 0u);
  assert_int_equal(ifpm_particles_periodic(NULL, NULL, NULL), 0u);
  ifpm_particles_free(p);
}

/* A support of half the period or more is refused at init, naming the axis; the approximator's
   previous plan is kept. */
static void test_reach_of_half_a_period(void **state) {
  (void)state;
  size_t n;
  double *x = lattice(2, 8, &n);
  ifpm_particles *p = periodic_particles(2, n, x, 2u); /* y periodic, period 1 */
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.15);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_sph, 2, k);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  ifpm_kernel *wide = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.25); /* support 0.5 */
  ifpm_approx *b = ifpm_approx_alloc(ifpm_approx_sph, 2, wide);
  assert_int_equal(ifpm_approx_init(b, p), IFPM_EINVAL);
  if (!strstr(ifpm_last_error(), "axis 1")) fail_msg("%s", ifpm_last_error());
  assert_int_equal(ifpm_approx_size(b), 0);
  /* with no periodic axis the same support is fine */
  IFPM_ASSERT_OK(ifpm_particles_set_periodic(p, 0, NULL, NULL));
  IFPM_ASSERT_OK(ifpm_approx_init(b, p));
  ifpm_approx_free(a);
  ifpm_approx_free(b);
  ifpm_kernel_free(k);
  ifpm_kernel_free(wide);
  ifpm_particles_free(p);
  free(x);
}

/* On a periodic lattice every row is the same function of the offsets: a field shifted by one
   lattice step along an axis gives every output shifted by that step (to rounding: a stencil's
   entries may be summed in another order). Random field values, so that a row that differs
   anywhere shows. */
static void check_lattice_rows(const char *method, size_t dim, int order) {
  const size_t side = dim == 3 ? 8 : 16;
  size_t n;
  double *x = lattice(dim, side, &n);
  ifpm_particles *p = periodic_particles(dim, n, x, (1u << dim) - 1);
  ifpm_kernel *k;
  ifpm_approx *a = approx_on(method, dim, (order == 2 ? 1.6 : 1.2) / (double)side, order, p, &k);
  assert_int_equal(ifpm_approx_size(a), n);
  assert_int_equal(ifpm_approx_sources(a), n);
  double *f = malloc(n * sizeof *f), *g = malloc(n * sizeof *g);
  double *vf = malloc(n * sizeof *vf), *vg = malloc(n * sizeof *vg);
  double *gf = malloc(n * dim * sizeof *gf), *gg = malloc(n * dim * sizeof *gg);
  double *lf = malloc(n * sizeof *lf), *lg = malloc(n * sizeof *lg);
  uint64_t seed = 11;
  for (size_t i = 0; i < n; ++i) f[i] = 2 * test_uniform(&seed) - 1;
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, vf, gf));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lf));
  size_t stride = 1;
  for (size_t axis = 0; axis < dim; ++axis, stride *= side) {
    /* g(x) = f(x + step along axis): g_i = f_{i + stride}, wrapped within the axis */
    for (size_t i = 0; i < n; ++i) {
      const size_t coordinate = i / stride % side, next = (coordinate + 1) % side;
      g[i] = f[i + (next - coordinate) * stride];
    }
    IFPM_ASSERT_OK(ifpm_approx_apply(a, g, vg, gg));
    IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, g, lg));
    for (size_t i = 0; i < n; ++i) {
      const size_t coordinate = i / stride % side, next = (coordinate + 1) % side;
      const size_t j = i + (next - coordinate) * stride;
      IFPM_ASSERT_NEAR(vg[i], vf[j], 1e-12);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(gg[i * dim + d], gf[j * dim + d], 1e-12 * (double)side);
      IFPM_ASSERT_NEAR(lg[i], lf[j], 1e-12 * (double)(side * side));
    }
  }
  /* apply_many of the two fields: the two applies, bit for bit */
  double *both = malloc(2 * n * sizeof *both), *vboth = malloc(2 * n * sizeof *vboth);
  double *gboth = malloc(2 * n * dim * sizeof *gboth);
  for (size_t i = 0; i < n; ++i) both[2 * i] = f[i], both[2 * i + 1] = g[i];
  IFPM_ASSERT_OK(ifpm_approx_apply_many(a, 2, both, vboth, gboth));
  for (size_t i = 0; i < n; ++i) {
    IFPM_ASSERT_NEAR(vboth[2 * i], vf[i], 0);
    IFPM_ASSERT_NEAR(vboth[2 * i + 1], vg[i], 0);
    for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(gboth[(2 * i) * dim + d], gf[i * dim + d], 0);
  }
  free(both); free(vboth); free(gboth);
  free(f); free(g); free(vf); free(vg); free(gf); free(gg); free(lf); free(lg);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
}

static void test_lattice_rows_are_the_same(void **state) {
  (void)state;
  for (int m = 0; m < 3; ++m)
    for (size_t dim = 1; dim <= 3; ++dim)
      for (int order = 1; order <= (m == 0 ? 1 : 2); ++order) check_lattice_rows(methods[m], dim, order);
  /* automatic supports: the k-th neighbour found across the faces as inside */
  support_neighbours = 8;
  check_lattice_rows("sph", 2, 1);
  check_lattice_rows("fpm", 2, 1);
  support_neighbours = 0;
}

/* A field that wraps, sin 2 pi x cos 2 pi y, on a jittered periodic lattice (each particle moved
   by up to 0.2 spacings, a seeded draw) of side 16 and 32: the largest gradient error (in units
   of 2 pi) of the rows within 3h of a face against that of the others, and how both fall with
   the spacing; the Laplacian's likewise (in units of 8 pi^2). */
typedef struct {
  double gradient_near, gradient_inside, laplacian_near, laplacian_inside;
} wrap_errors;

static wrap_errors errors_across_the_wrap(const char *method, size_t side, int threads) {
  const size_t n = side * side;
  double *x = malloc(n * 2 * sizeof *x);
  uint64_t seed = 5;
  for (size_t i = 0; i < n; ++i)
    for (size_t d = 0; d < 2; ++d)
      x[2 * i + d] = ((double)((d == 0 ? i : i / side) % side) + 0.2 * (2 * test_uniform(&seed) - 1)) / (double)side;
  ifpm_particles *p = periodic_particles(2, n, x, 3u);
  const double *wrapped = ifpm_particles_positions(p), h = 1.2 / (double)side;
  ifpm_kernel *k = strcmp(method, "ifpm") == 0 ? NULL : ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, h);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), 2, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_count_flagged(a), 0);
  double *f = malloc(n * sizeof *f), *grad = malloc(2 * n * sizeof *grad), *lap = malloc(n * sizeof *lap);
  for (size_t i = 0; i < n; ++i) f[i] = sin(2 * M_PI * wrapped[2 * i]) * cos(2 * M_PI * wrapped[2 * i + 1]);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, grad));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  wrap_errors e = {0, 0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const double X = wrapped[2 * i], Y = wrapped[2 * i + 1];
    const double gx = 2 * M_PI * cos(2 * M_PI * X) * cos(2 * M_PI * Y), gy = -2 * M_PI * sin(2 * M_PI * X) * sin(2 * M_PI * Y);
    const double gradient = fmax(fabs(grad[2 * i] - gx), fabs(grad[2 * i + 1] - gy)) / (2 * M_PI);
    const double laplacian = fabs(lap[i] + 8 * M_PI * M_PI * f[i]) / (8 * M_PI * M_PI);
    const int near = fmin(fmin(X, 1 - X), fmin(Y, 1 - Y)) < 3 * h;
    double *g = near ? &e.gradient_near : &e.gradient_inside, *l = near ? &e.laplacian_near : &e.laplacian_inside;
    *g = fmax(*g, gradient);
    *l = fmax(*l, laplacian);
  }
  free(f); free(grad); free(lap);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
  return e;
}

/* Measured (side 16, 32): FPM gradient 7.7e-2, 3.1e-2 near the faces and 7.8e-2, 3.1e-2 inside,
   Laplacian 4.6e-2, 1.2e-2 near and 4.7e-2, 1.3e-2 inside; IFPM gradient 1.04e-1, 5.6e-2 near and
   9.8e-2, 6.4e-2 inside, Laplacian 1.06e-1, 2.8e-2 near and 1.06e-1, 2.7e-2 inside. The faces'
   errors are the interior's (within 1.3x, bounded by 1.5x here); the gradient falls at first
   order (for a halved spacing FPM 2.5x, IFPM 1.9x near and 1.55x inside: at least 1.4x), the
   Laplacian at second (3.8x: at least 3x). The same on two threads, to the bit. */
static void test_fields_converge_across_the_wrap(void **state) {
  (void)state;
  for (int m = 1; m < 3; ++m) {
    const wrap_errors coarse = errors_across_the_wrap(methods[m], 16, 1), fine = errors_across_the_wrap(methods[m], 32, 1);
    const wrap_errors two_threads = errors_across_the_wrap(methods[m], 32, 2);
    assert_memory_equal(&fine, &two_threads, sizeof fine);
    const wrap_errors runs[2] = {coarse, fine};
    for (int r = 0; r < 2; ++r) {
      IFPM_ASSERT_AT_MOST((size_t)(runs[r].gradient_near / runs[r].gradient_inside * 100), 150);
      IFPM_ASSERT_AT_MOST((size_t)(runs[r].laplacian_near / runs[r].laplacian_inside * 100), 150);
    }
    if (!(coarse.gradient_near >= 1.4 * fine.gradient_near && coarse.gradient_inside >= 1.4 * fine.gradient_inside))
      fail_msg("%s: gradient errors %g, %g (near) and %g, %g (inside) do not fall at first order", methods[m],
               coarse.gradient_near, fine.gradient_near, coarse.gradient_inside, fine.gradient_inside);
    if (!(coarse.laplacian_near >= 3 * fine.laplacian_near && coarse.laplacian_inside >= 3 * fine.laplacian_inside))
      fail_msg("%s: Laplacian errors %g, %g (near) and %g, %g (inside) do not fall at second order", methods[m],
               coarse.laplacian_near, fine.laplacian_near, coarse.laplacian_inside, fine.laplacian_inside);
  }
}

/* Targets anywhere are taken into the box: points a period apart get the same rows, and a
   target on a particle reproduces a periodic field's value there as the particle's row does. */
static void test_targets_are_wrapped(void **state) {
  (void)state;
  size_t n;
  double *x = lattice(2, 16, &n);
  ifpm_particles *p = periodic_particles(2, n, x, 3u);
  const size_t m = 40;
  double *y = malloc(m * 2 * sizeof *y), *shifted = malloc(m * 2 * sizeof *shifted);
  uint64_t seed = 9;
  for (size_t e = 0; e < 2 * m; ++e) {
    y[e] = test_uniform(&seed);
    shifted[e] = y[e] + (double)((int)(e % 3) - 1) * 2.0; /* two periods left, none, or right */
  }
  double *f = malloc(n * sizeof *f);
  for (size_t i = 0; i < n; ++i) f[i] = sin(2 * M_PI * x[2 * i]) + cos(2 * M_PI * x[2 * i + 1]);
  for (int method = 0; method < 3; ++method) {
    ifpm_kernel *k = method == 2 ? NULL : ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 / 16);
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(methods[method]), 2, k),
                *b = ifpm_approx_alloc(ifpm_approx_type_by_name(methods[method]), 2, k);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, m));
    IFPM_ASSERT_OK(ifpm_approx_init_targets(b, p, shifted, m));
    double va[40], vb[40], ga[80], gb[80];
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, va, ga));
    IFPM_ASSERT_OK(ifpm_approx_apply(b, f, vb, gb));
    for (size_t t = 0; t < m; ++t) {
      IFPM_ASSERT_NEAR(va[t], vb[t], 1e-12);
      IFPM_ASSERT_NEAR(ga[2 * t], gb[2 * t], 1e-10);
      IFPM_ASSERT_NEAR(ga[2 * t + 1], gb[2 * t + 1], 1e-10);
    }
    ifpm_approx_free(a);
    ifpm_approx_free(b);
    ifpm_kernel_free(k);
  }
  free(f); free(y); free(shifted);
  ifpm_particles_free(p);
  free(x);
}

/* Volumes from the number density sum across the faces: on a periodic lattice every particle
   gets the same volume (without periodicity the faces' particles get larger ones); a support of
   half a period is refused, the volumes unchanged. */
static void test_density_volumes_across_the_wrap(void **state) {
  (void)state;
  size_t n;
  double *x = lattice(2, 16, &n);
  ifpm_particles *p = periodic_particles(2, n, x, 3u);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 / 16);
  IFPM_ASSERT_OK(ifpm_particles_volumes_from_density(p, k));
  const double *v = ifpm_particles_volumes(p);
  for (size_t i = 0; i < n; ++i) IFPM_ASSERT_REL(v[i], v[0], 1e-14, 0);
  /* the discrete normalisation of the cubic spline at h = 1.2 spacings: close to the cell's area */
  IFPM_ASSERT_REL(v[0], 1.0 / (double)n, 0.05, 0);
  ifpm_kernel *wide = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.3);
  const double before = v[0];
  assert_int_equal(ifpm_particles_volumes_from_density(p, wide), IFPM_EINVAL);
  IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[0], before, 0);
  IFPM_ASSERT_OK(ifpm_particles_set_periodic(p, 0, NULL, NULL));
  IFPM_ASSERT_OK(ifpm_particles_volumes_from_density(p, k));
  if (!(ifpm_particles_volumes(p)[0] > 1.2 * ifpm_particles_volumes(p)[n / 2 + 8])) fail_msg("corner not larger");
  ifpm_kernel_free(k);
  ifpm_kernel_free(wide);
  ifpm_particles_free(p);
  free(x);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_arguments),
      cmocka_unit_test(test_reach_of_half_a_period),
      cmocka_unit_test(test_lattice_rows_are_the_same),
      cmocka_unit_test(test_fields_converge_across_the_wrap),
      cmocka_unit_test(test_targets_are_wrapped),
      cmocka_unit_test(test_density_volumes_across_the_wrap),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
