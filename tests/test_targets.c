/* ifpm_approx_init_targets: evaluation at points that are not particles, and the owned-first
   form (targets NULL) whose rows equal a full init's bit for bit. */
#include "ifpm_test.h"

static const char *const methods[] = {"sph", "fpm", "ifpm"};

/* An approximator of method with the cubic spline at h = h_factor mean spacings of n particles
   in the unit box (not initialised). */
static ifpm_approx *alloc_approx(const char *method, size_t dim, size_t n, double h_factor) {
  const double spacing = pow(1.0 / (double)n, 1.0 / (double)dim);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h_factor * spacing);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, k);
  assert_non_null(a);
  ifpm_kernel_free(k);
  return a;
}

static ifpm_particles *unit_box_particles(size_t dim, size_t n, uint64_t seed, double **x_out) {
  double *x = test_random_points(n, dim, 1.0, seed);
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  *x_out = x;
  return p;
}

/* The first m of n particles as targets: value, gradient, cond and flags of those rows are the
   bytes of a full init's, for every method and dimension. */
static void test_owned_first_rows_equal_a_full_init(void **state) {
  (void)state;
  const size_t n = 900, m = 350;
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 3; ++method) {
      double *x;
      ifpm_particles *p = unit_box_particles(dim, n, 40 + dim, &x);
      ifpm_approx *full = alloc_approx(methods[method], dim, n, 1.2);
      ifpm_approx *owned = alloc_approx(methods[method], dim, n, 1.2);
      IFPM_ASSERT_OK(ifpm_approx_init(full, p));
      IFPM_ASSERT_OK(ifpm_approx_init_targets(owned, p, NULL, m));
      assert_int_equal(ifpm_approx_size(owned), m);
      assert_int_equal(ifpm_approx_sources(owned), n);
      assert_int_equal(ifpm_approx_sources(full), n);
      double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value), *grad = malloc(n * dim * sizeof *grad);
      double *owned_value = malloc(m * sizeof *owned_value), *owned_grad = malloc(m * dim * sizeof *owned_grad);
      double *cond = malloc(n * sizeof *cond), *owned_cond = malloc(m * sizeof *owned_cond);
      unsigned *flags = malloc(n * sizeof *flags), *owned_flags = malloc(m * sizeof *owned_flags);
      for (size_t i = 0; i < n; ++i) f[i] = sin(4.0 * x[i * dim]) + x[i * dim + dim - 1] * x[i * dim + dim - 1];
      IFPM_ASSERT_OK(ifpm_approx_apply(full, f, value, grad));
      IFPM_ASSERT_OK(ifpm_approx_apply(owned, f, owned_value, owned_grad));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(full, cond, flags));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(owned, owned_cond, owned_flags));
      if (memcmp(value, owned_value, m * sizeof(double)) || memcmp(grad, owned_grad, m * dim * sizeof(double)))
        fail_msg("%s %zuD: owned-first rows differ from a full init's", methods[method], dim);
      assert_memory_equal(cond, owned_cond, m * sizeof(double));
      assert_memory_equal(flags, owned_flags, m * sizeof(unsigned));
      size_t flagged = 0;
      for (size_t i = 0; i < m; ++i) flagged += flags[i] != 0;
      assert_int_equal(ifpm_approx_count_flagged(owned), flagged);
      free(f), free(value), free(grad), free(owned_value), free(owned_grad);
      free(cond), free(owned_cond), free(flags), free(owned_flags), free(x);
      ifpm_approx_free(full);
      ifpm_approx_free(owned);
      ifpm_particles_free(p);
    }
}

/* A linear field at 10^5 random targets inside the cloud of 2*10^4 sources: FPM (h = 2
   spacings, so that every support holds a full-order system) and IFPM reproduce it to
   rounding at every target, with no target flagged but the full-order repairs (IFPM's
   stencils, FPM's widened supports). */
static void test_linear_field_at_random_targets(void **state) {
  (void)state;
  const size_t n = 20000, m = 100000, dim = 2;
  double *x;
  ifpm_particles *p = unit_box_particles(dim, n, 7, &x);
  double *y = test_random_points(m, dim, 1.0, 8);
  double *f = malloc(n * sizeof *f), *value = malloc(m * sizeof *value), *grad = malloc(m * dim * sizeof *grad);
  unsigned *flags = malloc(m * sizeof *flags);
  for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(&x[i * dim], dim);
  for (int method = 1; method < 3; ++method) {
    ifpm_approx *a = alloc_approx(methods[method], dim, n, 2.0);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, m));
    assert_int_equal(ifpm_approx_size(a), m);
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    size_t repaired = 0, extrapolated = 0, widened = 0;
    for (size_t t = 0; t < m; ++t) {
      if (flags[t] & ~(unsigned)(IFPM_FLAG_STENCIL_REPAIRED | IFPM_FLAG_SUPPORT_WIDENED | IFPM_FLAG_EXTRAPOLATED))
        fail_msg("%s: target %zu has flags 0x%x", methods[method], t, flags[t]);
      repaired += (flags[t] & IFPM_FLAG_STENCIL_REPAIRED) != 0;
      widened += (flags[t] & IFPM_FLAG_SUPPORT_WIDENED) != 0;
      extrapolated += (flags[t] & IFPM_FLAG_EXTRAPOLATED) != 0;
      IFPM_ASSERT_NEAR(value[t], test_linear_at(&y[t * dim], dim), 1e-12);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(grad[t * dim + d], TEST_SLOPE[d], 1e-9);
    }
    if (method == 1) assert_int_equal(repaired, 0);
    if (method == 2) assert_int_equal(widened, 0);
    IFPM_ASSERT_AT_MOST(widened, 10); /* FPM: 1 measured, a target in a sparse spot */
    IFPM_ASSERT_AT_MOST(repaired, m / 10); /* IFPM: ~5% of nearest triples exceed STENCIL_COND */
    /* targets beyond the outermost of 2*10^4 random sources: a strip ~ 1/n wide along 4 faces */
    IFPM_ASSERT_AT_MOST(extrapolated, 100);
    ifpm_approx_free(a);
  }
  free(f), free(value), free(grad), free(flags), free(x), free(y);
  ifpm_particles_free(p);
}

/* Targets outside the cloud: flagged EXTRAPOLATED, finite. Just outside (0.02 beyond a face)
   FPM and IFPM still reproduce the linear field; far away (no source within FPM's support, even
   widened) FPM gives the nearest source's value with gradient 0, flagged ISOLATED | REDUCED_ORDER, SPH gives
   0 (ISOLATED), and IFPM's fit through the nearest sources still reproduces the linear field. */
static void test_targets_outside_the_cloud(void **state) {
  (void)state;
  const size_t n = 2000, dim = 2;
  double *x;
  ifpm_particles *p = unit_box_particles(dim, n, 11, &x);
  const double y[] = {0.5, 0.5, 1.02, 0.5, -0.02, 0.3, 5.0, 5.0};
  const size_t m = 4;
  double f[2000], value[4], grad[8];
  unsigned flags[4];
  for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(&x[i * dim], dim);
  /* the source nearest to (5, 5) */
  size_t nearest = 0;
  for (size_t i = 1; i < n; ++i)
    if (hypot(x[2 * i] - 5, x[2 * i + 1] - 5) < hypot(x[2 * nearest] - 5, x[2 * nearest + 1] - 5)) nearest = i;
  for (int method = 0; method < 3; ++method) {
    ifpm_approx *a = alloc_approx(methods[method], dim, n, 2.0);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, m));
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    for (size_t t = 0; t < m; ++t) {
      assert_true(isfinite(value[t]) && isfinite(grad[2 * t]) && isfinite(grad[2 * t + 1]));
      assert_int_equal((flags[t] & IFPM_FLAG_EXTRAPOLATED) != 0, t > 0);
    }
    if (method == 0) {
      assert_int_equal(flags[3], IFPM_FLAG_EXTRAPOLATED | IFPM_FLAG_ISOLATED);
      IFPM_ASSERT_NEAR(value[3], 0.0, 0.0);
      ifpm_approx_free(a);
      continue;
    }
    for (size_t t = 0; t < 3; ++t) {
      IFPM_ASSERT_NEAR(value[t], test_linear_at(&y[2 * t], dim), 1e-12);
      IFPM_ASSERT_NEAR(grad[2 * t], TEST_SLOPE[0], 1e-9);
      IFPM_ASSERT_NEAR(grad[2 * t + 1], TEST_SLOPE[1], 1e-9);
    }
    if (method == 1) {
      /* supports up to 5.96x wider fall short of the cloud too: the target's own is kept */
      assert_int_equal(flags[3], IFPM_FLAG_EXTRAPOLATED | IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER);
      IFPM_ASSERT_NEAR(value[3], f[nearest], 0.0);
      IFPM_ASSERT_NEAR(grad[6], 0.0, 0.0);
      IFPM_ASSERT_NEAR(grad[7], 0.0, 0.0);
    } else {
      assert_int_equal(flags[3] & (IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED), 0);
      /* 5 units from a cloud of spacing 0.02: the fit extrapolates 250 spacings, rounding grows with it */
      IFPM_ASSERT_NEAR(value[3], test_linear_at(&y[6], dim), 1e-9);
      IFPM_ASSERT_NEAR(grad[6], TEST_SLOPE[0], 1e-9);
      IFPM_ASSERT_NEAR(grad[7], TEST_SLOPE[1], 1e-9);
    }
    ifpm_approx_free(a);
  }
  free(x);
  ifpm_particles_free(p);
}

/* Targets as far from the cloud as the library accepts (a span whose square is finite):
   flagged, finite, for every method. */
static void test_targets_at_the_edge_of_the_range(void **state) {
  (void)state;
  const size_t n = 500, dim = 2;
  double *x;
  ifpm_particles *p = unit_box_particles(dim, n, 5, &x);
  const double y[] = {1e150, 0.5, -1e150, -1e150, 0.5, 3e153};
  const size_t m = 3;
  double f[500], value[3], grad[6];
  unsigned flags[3];
  for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(&x[i * dim], dim);
  for (int method = 0; method < 3; ++method) {
    ifpm_approx *a = alloc_approx(methods[method], dim, n, 2.0);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, m));
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    for (size_t t = 0; t < m; ++t) {
      assert_true(isfinite(value[t]) && isfinite(grad[2 * t]) && isfinite(grad[2 * t + 1]));
      assert_true(flags[t] & IFPM_FLAG_EXTRAPOLATED);
      if (method < 2) assert_true(flags[t] & IFPM_FLAG_ISOLATED); /* no source in the support */
    }
    ifpm_approx_free(a);
  }
  free(x);
  ifpm_particles_free(p);
}

/* apply_many on a target plan equals its single applies bit for bit. Targets at the particles'
   own positions: SPH and FPM give a full init's values to rounding (the stencils are the same
   sets); IFPM's fit at a point takes the nearest sources, the coincident particle first, so it
   returns that particle's value where the nearest set was used as such (a full init fits
   through the dim+1 others instead). */
static void test_many_fields_and_targets_at_the_particles(void **state) {
  (void)state;
  const size_t n = 1500, dim = 3, k = 2;
  double *x;
  ifpm_particles *p = unit_box_particles(dim, n, 21, &x);
  double *f = malloc(n * k * sizeof *f), *single = malloc(n * sizeof *single);
  double *value = malloc(n * k * sizeof *value), *grad = malloc(n * k * dim * sizeof *grad);
  double *one_value = malloc(n * sizeof *one_value), *one_grad = malloc(n * dim * sizeof *one_grad);
  double *full_value = malloc(n * sizeof *full_value);
  unsigned *flags = malloc(n * sizeof *flags);
  for (size_t i = 0; i < n; ++i) f[i * k] = cos(3 * x[i * dim]), f[i * k + 1] = x[i * dim + 1] * x[i * dim + 2];
  for (int method = 0; method < 3; ++method) {
    ifpm_approx *a = alloc_approx(methods[method], dim, n, 1.5), *full = alloc_approx(methods[method], dim, n, 1.5);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, x, n));
    IFPM_ASSERT_OK(ifpm_approx_init(full, p));
    IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    if (method == 2) IFPM_ASSERT_AT_MOST(ifpm_approx_count_flagged(a), n / 4); /* measured ~9% repaired */
    for (size_t c = 0; c < k; ++c) {
      for (size_t i = 0; i < n; ++i) single[i] = f[i * k + c];
      IFPM_ASSERT_OK(ifpm_approx_apply(a, single, one_value, one_grad));
      IFPM_ASSERT_OK(ifpm_approx_apply(full, single, full_value, NULL));
      for (size_t i = 0; i < n; ++i) {
        assert_memory_equal(&value[i * k + c], &one_value[i], sizeof(double));
        assert_memory_equal(&grad[(i * k + c) * dim], &one_grad[i * dim], dim * sizeof(double));
        if (method == 2 && flags[i] != 0) continue; /* a repaired fit need not pass through f_i */
        if (!(fabs(one_value[i] - (method < 2 ? full_value[i] : single[i])) <= 1e-12))
          fail_msg("%s: target %zu: %.17g, expected %.17g", methods[method], i, one_value[i],
                   method < 2 ? full_value[i] : single[i]);
      }
    }
    ifpm_approx_free(a);
    ifpm_approx_free(full);
  }
  free(f), free(single), free(value), free(grad), free(one_value), free(one_grad), free(full_value), free(flags), free(x);
  ifpm_particles_free(p);
}

/* Every error condition, provoked; a failed init keeps the previous plan. */
static void test_errors(void **state) {
  (void)state;
  const size_t n = 100, dim = 2;
  double *x;
  ifpm_particles *p = unit_box_particles(dim, n, 3, &x);
  ifpm_approx *a = alloc_approx("fpm", dim, n, 2.0);
  const double y[] = {0.5, 0.5, NAN, 0.1, 0.2, 0.2};
  assert_int_equal(ifpm_approx_init_targets(NULL, p, y, 1), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_init_targets(a, NULL, y, 1), IFPM_EINVAL);
  IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, 1));
  assert_int_equal(ifpm_approx_size(a), 1);
  assert_int_equal(ifpm_approx_init_targets(a, p, y, 0), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "m is 0"));
  assert_int_equal(ifpm_approx_init_targets(a, p, NULL, n + 1), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "exceeds the 100 sources"));
  assert_int_equal(ifpm_approx_init_targets(a, p, y, 3), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "targets[2*1+0] is NaN"));
  const double far[] = {1e300, 0.0};
  assert_int_equal(ifpm_approx_init_targets(a, p, far, 1), IFPM_EDOM);
  ifpm_particles *p3 = test_particles(3, 2, (double[]){0, 0, 0, 1, 1, 1}, 0);
  assert_int_equal(ifpm_approx_init_targets(a, p3, y, 1), IFPM_EBADLEN);
  assert_int_equal(ifpm_approx_size(a), 1); /* the plan of the last successful init */
  /* Strict mode names the target: (5, 5) has no source in its support. */
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  const double outside[] = {0.5, 0.5, 5.0, 5.0};
  assert_int_equal(ifpm_approx_init_targets(a, p, outside, 2), IFPM_ESING);
  assert_non_null(strstr(ifpm_last_error(), "target 1 "));
  assert_int_equal(ifpm_approx_size(a), 1);
  /* apply reads n source values and writes m rows. */
  double f[100], value[1] = {-1}, grad[2] = {-1, -1};
  for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(&x[i * dim], dim);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  IFPM_ASSERT_NEAR(value[0], test_linear_at(y, dim), 1e-12);
  ifpm_approx_free(a);
  ifpm_particles_free(p);
  ifpm_particles_free(p3);
  free(x);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_owned_first_rows_equal_a_full_init),
      cmocka_unit_test(test_linear_field_at_random_targets),
      cmocka_unit_test(test_targets_outside_the_cloud),
      cmocka_unit_test(test_targets_at_the_edge_of_the_range),
      cmocka_unit_test(test_many_fields_and_targets_at_the_particles),
      cmocka_unit_test(test_errors),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
