/* Supports that fit the cloud: per-particle smoothing lengths (gather), automatic supports from
   the k-th nearest neighbour, FPM's support repair, and volumes from the number density. */
#include "ifpm_test.h"

/* An approximator of the named method with a cubic-spline kernel of smoothing length h,
   parameters set, not initialised. */
static ifpm_approx *kernel_approx(const char *method, size_t dim, double h, ifpm_kernel **kernel) {
  *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
  assert_non_null(*kernel);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, *kernel);
  assert_non_null(a);
  return a;
}

/* value (n) and grad (n*dim) of a on f, and its flags; the caller frees the three. */
typedef struct {
  double *value, *grad;
  unsigned *flags;
} outputs;

static outputs apply_all(const ifpm_approx *a, const double *f, size_t n, size_t dim) {
  outputs o = {malloc(n * sizeof(double)), malloc(n * dim * sizeof(double)), malloc(n * sizeof(unsigned))};
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, o.value, o.grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, o.flags));
  return o;
}

static void free_outputs(outputs *o) {
  free(o->value);
  free(o->grad);
  free(o->flags);
}

static double *linear_field(const double *x, size_t n, size_t dim) {
  double *f = malloc(n * sizeof *f);
  for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(&x[i * dim], dim);
  return f;
}

/* Bad smoothing lengths are refused naming the first bad index, and nothing is written. */
static void test_smoothing_lengths_are_checked(void **state) {
  (void)state;
  ifpm_particles *p = test_particles(3, 4, (double[]){0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1}, 0);
  assert_null(ifpm_particles_smoothing_lengths(p));
  const double good[4] = {0.5, 1.0, 2.0, 1e-10};
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, good));
  const double bad[][4] = {{0.5, NAN, 1, 1}, {0.5, 1, INFINITY, 1}, {0.5, 1, 1, 0.0},
                           {-1, 1, 1, 1},    {0.5, 1, 1e-61, 1},    {0.5, 1e61, 1, 1}};
  const char *index[] = {"h[1]", "h[2]", "h[3]", "h[0]", "h[2]", "h[1]"};
  for (size_t c = 0; c < sizeof bad / sizeof bad[0]; ++c) {
    assert_int_equal(ifpm_particles_set_smoothing_lengths(p, bad[c]), IFPM_EDOM);
    if (!strstr(ifpm_last_error(), index[c])) fail_msg("case %zu: \"%s\" does not name %s", c, ifpm_last_error(), index[c]);
    const double *kept = ifpm_particles_smoothing_lengths(p);
    assert_non_null(kept);
    for (int i = 0; i < 4; ++i) IFPM_ASSERT_NEAR(kept[i], good[i], 0);
  }
  assert_int_equal(ifpm_particles_set_smoothing_lengths(NULL, good), IFPM_EINVAL);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, NULL));
  assert_null(ifpm_particles_smoothing_lengths(p));
  ifpm_particles_free(p);
}

/* The new parameters' ranges, and k > n - 1 at init. */
static void test_support_parameters_are_checked(void **state) {
  (void)state;
  ifpm_kernel *k;
  ifpm_approx *a = kernel_approx("fpm", 2, 0.1, &k);
  double value = -1;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, &value));
  IFPM_ASSERT_NEAR(value, 0, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_FACTOR, &value));
  IFPM_ASSERT_NEAR(value, 1.5, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_REPAIR, &value));
  IFPM_ASSERT_NEAR(value, 1, 0);
  const double bad_neighbours[] = {-1, 2.5, NAN, INFINITY, 2e9};
  for (size_t c = 0; c < 5; ++c)
    assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, bad_neighbours[c]), IFPM_EINVAL);
  const double bad_factor[] = {1.0, 0.5, -2, NAN, INFINITY};
  for (size_t c = 0; c < 5; ++c)
    assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_FACTOR, bad_factor[c]), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 0.5), IFPM_EINVAL);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_FACTOR, &value));
  IFPM_ASSERT_NEAR(value, 1.5, 0); /* unchanged by the refusals */

  ifpm_particles *p = test_particles(2, 4, (double[]){0, 0, 1, 0, 0, 1, 1, 1}, 0.25);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 4));
  assert_int_equal(ifpm_approx_init(a, p), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "SUPPORT_NEIGHBOURS = 4"));
  assert_int_equal(ifpm_approx_size(a), 0);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 3));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_size(a), 4);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

/* Smoothing lengths all equal to the kernel's h change nothing, bit for bit. */
static void test_equal_lengths_are_the_kernel(void **state) {
  (void)state;
  const size_t n = 3000, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 5);
  double *f = linear_field(x, n, dim);
  const double h = 1.2 / sqrt((double)n);
  double *lengths = malloc(n * sizeof *lengths);
  for (size_t i = 0; i < n; ++i) lengths[i] = h;
  const char *methods[] = {"sph", "fpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
    ifpm_kernel *k;
    ifpm_approx *a = kernel_approx(methods[m], dim, h, &k);
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs fixed = apply_all(a, f, n, dim);
    IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs own = apply_all(a, f, n, dim);
    for (size_t i = 0; i < n; ++i) {
      IFPM_ASSERT_NEAR(own.value[i], fixed.value[i], 0);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(own.grad[i * dim + d], fixed.grad[i * dim + d], 0);
      assert_int_equal(own.flags[i], fixed.flags[i]);
    }
    free_outputs(&fixed);
    free_outputs(&own);
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
    ifpm_particles_free(p);
  }
  free(lengths);
  free(f);
  free(x);
}

/* SPH gathers: particle i's sums use W(x_i - x_j; h_i), recomputed here with a kernel of h_i. */
static void test_sph_gathers_with_its_own_length(void **state) {
  (void)state;
  const size_t n = 400, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 8);
  double *lengths = malloc(n * sizeof *lengths), *f = malloc(n * sizeof *f);
  for (size_t i = 0; i < n; ++i) {
    lengths[i] = 0.03 + 0.09 * x[i * dim]; /* 4x across the set: the kd-tree answers */
    f[i] = sin(3 * x[i * dim]) + x[i * dim + 1];
  }
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
  ifpm_kernel *k;
  ifpm_approx *a = kernel_approx("sph", dim, 0.5, &k); /* its h is not used */
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  outputs o = apply_all(a, f, n, dim);
  for (size_t i = 0; i < n; ++i) {
    ifpm_kernel *own = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, lengths[i]);
    double value = 0, grad[2] = {0, 0};
    for (size_t j = 0; j < n; ++j) {
      const double r[2] = {x[i * dim] - x[j * dim], x[i * dim + 1] - x[j * dim + 1]};
      double w, dw[2];
      IFPM_ASSERT_OK(ifpm_kernel_eval(own, r, &w, dw));
      value += f[j] * w / (double)n;
      grad[0] += f[j] * dw[0] / (double)n;
      grad[1] += f[j] * dw[1] / (double)n;
    }
    IFPM_ASSERT_REL(o.value[i], value, 1e-13, 1.0);
    IFPM_ASSERT_REL(o.grad[2 * i], grad[0], 1e-13, 1.0 / lengths[i]);
    IFPM_ASSERT_REL(o.grad[2 * i + 1], grad[1], 1e-13, 1.0 / lengths[i]);
    ifpm_kernel_free(own);
  }
  free_outputs(&o);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(f);
  free(lengths);
  free(x);
}

/* A graded set whose spacing grows 100x across it (a jittered grid mapped by
   x = (100^u - 1) / 99 on each axis): FPM with per-particle lengths (1.2 times the local
   spacing) and with automatic supports reproduces linear fields at every particle. */
static void test_graded_set_reproduces_linear_fields(void **state) {
  (void)state;
  const size_t side = 60, n = side * side, dim = 2;
  double *x = malloc(n * dim * sizeof *x), *lengths = malloc(n * sizeof *lengths);
  uint64_t seed = 77;
  const double step = 1.0 / (double)(side - 1), growth = log(100.0) / 99.0;
  for (size_t i = 0; i < n; ++i) {
    double spacing = 0;
    for (size_t d = 0; d < dim; ++d) {
      const double u = ((double)(d == 0 ? i % side : i / side) + 0.3 * (test_uniform(&seed) - 0.5)) * step;
      x[i * dim + d] = (pow(100.0, u) - 1) / 99.0;
      spacing = fmax(spacing, growth * pow(100.0, u) * step);
    }
    lengths[i] = 1.2 * spacing;
  }
  double *f = linear_field(x, n, dim);
  for (int automatic = 0; automatic < 2; ++automatic) {
    ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
    if (!automatic) IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
    ifpm_kernel *k;
    ifpm_approx *a = kernel_approx("fpm", dim, 0.01, &k);
    if (automatic) IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 9));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs o = apply_all(a, f, n, dim);
    size_t widened = 0;
    for (size_t i = 0; i < n; ++i) {
      if (o.flags[i] != IFPM_FLAG_OK && o.flags[i] != IFPM_FLAG_SUPPORT_WIDENED)
        fail_msg("%s: particle %zu flagged 0x%x", automatic ? "automatic" : "own lengths", i, o.flags[i]);
      widened += o.flags[i] != IFPM_FLAG_OK;
      IFPM_ASSERT_REL(o.value[i], f[i], 1e-12, 1.0);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(o.grad[i * dim + d], TEST_SLOPE[d], 1e-9);
    }
    const double mean_entries = (double)ifpm_approx_stencil_entries(a) / (double)n;
    printf("%s: %zu widened, %.1f entries per particle\n", automatic ? "automatic" : "own lengths", widened,
           mean_entries);
    free_outputs(&o);
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
    ifpm_particles_free(p);
  }
  free(f);
  free(lengths);
  free(x);
}

/* SUPPORT_NEIGHBOURS = k is the same as giving each particle h_i = factor * d_k(i) / 2 (the
   cubic spline's support is 2h), d_k found here by brute force. */
static void test_automatic_supports_are_the_kth_distance(void **state) {
  (void)state;
  const size_t n = 500, dim = 2, k_nearest = 9;
  const double factor = 1.7;
  double *x = test_random_points(n, dim, 1.0, 31);
  double *f = linear_field(x, n, dim), *lengths = malloc(n * sizeof *lengths), *dist = malloc(n * sizeof *dist);
  for (size_t i = 0; i < n; ++i) {
    size_t count = 0;
    for (size_t j = 0; j < n; ++j)
      if (j != i) dist[count++] = hypot(x[j * dim] - x[i * dim], x[j * dim + 1] - x[i * dim + 1]);
    for (size_t a = 0; a < k_nearest; ++a) /* partial selection: the k smallest first */
      for (size_t b = a + 1; b < count; ++b)
        if (dist[b] < dist[a]) {
          const double t = dist[a];
          dist[a] = dist[b];
          dist[b] = t;
        }
    lengths[i] = factor / 2.0 * dist[k_nearest - 1];
  }
  const char *methods[] = {"sph", "fpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
    ifpm_kernel *k;
    ifpm_approx *a = kernel_approx(methods[m], dim, 0.3, &k);
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, (double)k_nearest));
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_FACTOR, factor));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs automatic = apply_all(a, f, n, dim);
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
    IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
    a = kernel_approx(methods[m], dim, 0.3, &k);
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs own = apply_all(a, f, n, dim);
    for (size_t i = 0; i < n; ++i) {
      IFPM_ASSERT_REL(automatic.value[i], own.value[i], 1e-13, 1.0);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_REL(automatic.grad[i * dim + d], own.grad[i * dim + d], 1e-11, 1.0);
      assert_int_equal(automatic.flags[i], own.flags[i]);
    }
    free_outputs(&automatic);
    free_outputs(&own);
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
    ifpm_particles_free(p);
  }
  free(dist);
  free(lengths);
  free(f);
  free(x);
}

/* Automatic supports on a set a few subnormal spacings wide: the search grid's cell (the first
   neighbour radius, about 1e-321) has no finite reciprocal, so the kd-tree serves the queries.
   With the grid's queries in cells this init did not return (fuzz_api). Init ends with a
   clear answer: the plan, or a refusal whose message says why. */
static void test_automatic_supports_on_a_subnormal_set(void **state) {
  (void)state;
  const size_t n = 20, dim = 1;
  double x[20];
  for (size_t i = 0; i < n; ++i) x[i] = ldexp((double)i, -1070);
  const char *methods[] = {"sph", "fpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
    ifpm_kernel *k;
    ifpm_approx *a = kernel_approx(methods[m], dim, 0.3, &k);
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 4));
    const int status = ifpm_approx_init(a, p);
    if (status == IFPM_SUCCESS) {
      double f[20], value[20], grad[20];
      for (size_t i = 0; i < n; ++i) f[i] = 1.0 + (double)i;
      IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
      for (size_t i = 0; i < n; ++i) assert_true(isfinite(value[i]) && isfinite(grad[i]));
    } else {
      assert_int_equal(status, IFPM_EDOM);
      assert_true(strlen(ifpm_last_error()) > 0);
    }
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
    ifpm_particles_free(p);
  }
}

/* The support repair touches only the particles it flags: every other particle's outputs are
   those of SUPPORT_REPAIR = 0, bit for bit; the widened ones reproduce linear fields and are
   far more accurate on a smooth field than the fallback they replace. */
static void test_repair_touches_only_what_it_flags(void **state) {
  (void)state;
  const size_t n = 20000, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 4242);
  double *f = malloc(n * sizeof *f), *exact = malloc(n * dim * sizeof *exact);
  for (size_t i = 0; i < n; ++i) {
    f[i] = sin(3 * x[i * dim]) + x[i * dim + 1];
    exact[i * dim] = 3 * cos(3 * x[i * dim]);
    exact[i * dim + 1] = 1;
  }
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  ifpm_kernel *k;
  ifpm_approx *a = kernel_approx("fpm", dim, 1.2 / sqrt((double)n), &k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 0));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  outputs before = apply_all(a, f, n, dim);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 1));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  outputs after = apply_all(a, f, n, dim);
  size_t widened = 0;
  double widened_before = 0, widened_after = 0, others = 0; /* worst gradient errors */
  for (size_t i = 0; i < n; ++i) {
    double error_before = 0, error_after = 0;
    for (size_t d = 0; d < dim; ++d) {
      error_before = fmax(error_before, fabs(before.grad[i * dim + d] - exact[i * dim + d]));
      error_after = fmax(error_after, fabs(after.grad[i * dim + d] - exact[i * dim + d]));
    }
    if (after.flags[i] == IFPM_FLAG_SUPPORT_WIDENED) {
      ++widened;
      widened_before = fmax(widened_before, error_before);
      widened_after = fmax(widened_after, error_after);
      continue;
    }
    others = fmax(others, error_after);
    assert_int_equal(after.flags[i], IFPM_FLAG_OK);
    IFPM_ASSERT_NEAR(after.value[i], before.value[i], 0);
    for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(after.grad[i * dim + d], before.grad[i * dim + d], 0);
  }
  printf("%zu widened: worst gradient error %.3g without the repair, %.3g with it (others: %.3g)\n", widened,
         widened_before, widened_after, others);
  /* measured: 21 widened, whose worst error goes from 0.0672 to 0.0334 (some are boundary
     particles, one-sided whatever the support); the worst of the rest, 0.126, is a boundary
     particle's one-sided O(h) error, which widening would only increase */
  assert_true(widened > 0);
  IFPM_ASSERT_AT_MOST(widened, 60);
  assert_true(widened_after < others);
  assert_true(widened_after < 0.6 * widened_before);
  free_outputs(&before);
  free_outputs(&after);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(exact);
  free(f);
  free(x);
}

/* Volumes from the number density: on a uniform grid, interior particles get the cell area up
   to the kernel's discrete normalisation error; with per-particle lengths each particle uses
   its own; bad arguments are refused and nothing is written. */
static void test_volumes_from_density(void **state) {
  (void)state;
  const size_t side = 30, n = side * side, dim = 2;
  const double spacing = 1.0 / 30.0;
  double *x = malloc(n * dim * sizeof *x);
  for (size_t i = 0; i < n; ++i) {
    x[i * dim] = (double)(i % side) * spacing;
    x[i * dim + 1] = (double)(i / side) * spacing;
  }
  ifpm_particles *p = test_particles(dim, n, x, 0);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 * spacing);
  IFPM_ASSERT_OK(ifpm_particles_volumes_from_density(p, k));
  const double *v = ifpm_particles_volumes(p);
  double worst_interior = 0;
  for (size_t i = 0; i < n; ++i) {
    const size_t c = i % side, r = i / side;
    assert_true(isfinite(v[i]) && v[i] > 0);
    if (c >= 3 && c < side - 3 && r >= 3 && r < side - 3)
      worst_interior = fmax(worst_interior, fabs(v[i] / (spacing * spacing) - 1));
    else
      assert_true(v[i] > spacing * spacing); /* fewer neighbours at the edges: larger volumes */
  }
  printf("interior volumes within %.3g of the cell area\n", worst_interior);
  assert_true(worst_interior < 0.01);

  /* per-particle lengths: each volume is 1 / sum_j W(x_i - x_j; h_i), recomputed here */
  double *lengths = malloc(n * sizeof *lengths);
  for (size_t i = 0; i < n; ++i) lengths[i] = spacing * (1.0 + 2.0 * x[i * dim]);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
  IFPM_ASSERT_OK(ifpm_particles_volumes_from_density(p, k));
  v = ifpm_particles_volumes(p);
  for (size_t i = 0; i < n; i += 37) {
    ifpm_kernel *own = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, lengths[i]);
    double density = 0;
    for (size_t j = 0; j < n; ++j) {
      const double r[2] = {x[i * dim] - x[j * dim], x[i * dim + 1] - x[j * dim + 1]};
      double w;
      IFPM_ASSERT_OK(ifpm_kernel_eval(own, r, &w, NULL));
      density += w;
    }
    IFPM_ASSERT_REL(v[i], 1.0 / density, 1e-13, 0);
    ifpm_kernel_free(own);
  }

  const double kept = v[0];
  ifpm_kernel *k3 = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 3, 0.1);
  assert_int_equal(ifpm_particles_volumes_from_density(p, k3), IFPM_EBADLEN);
  assert_int_equal(ifpm_particles_volumes_from_density(p, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_particles_volumes_from_density(NULL, k), IFPM_EINVAL);
  IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[0], kept, 0);
  ifpm_kernel_free(k3);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(lengths);
  free(x);
}

/* Targets that are no particles take the smoothing length of their nearest source: at the
   sources' own positions they give the full init's values (to rounding: the reference differs). */
static void test_targets_take_the_nearest_length(void **state) {
  (void)state;
  const size_t n = 800, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 19);
  double *f = malloc(n * sizeof *f), *lengths = malloc(n * sizeof *lengths);
  for (size_t i = 0; i < n; ++i) {
    f[i] = sin(3 * x[i * dim]) + x[i * dim + 1];
    lengths[i] = (1.0 + 3.0 * x[i * dim + 1]) / sqrt((double)n);
  }
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
  const char *methods[] = {"sph", "fpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_kernel *k;
    ifpm_approx *a = kernel_approx(methods[m], dim, 0.3, &k);
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    outputs full = apply_all(a, f, n, dim);
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, x, n));
    outputs at = apply_all(a, f, n, dim);
    for (size_t i = 0; i < n; ++i) {
      IFPM_ASSERT_REL(at.value[i], full.value[i], 1e-12, 1.0);
      for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_REL(at.grad[i * dim + d], full.grad[i * dim + d], 1e-10, 1.0);
    }
    free_outputs(&full);
    free_outputs(&at);
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
  }
  ifpm_particles_free(p);
  free(lengths);
  free(f);
  free(x);
}

/* The pair-form Laplacians follow the supports: Brookshaw's row i is
   sum_j 2 V_j (f_j - f_i) (-r_ij . grad W(r_ij; h_i)) / |r_ij|^2, recomputed here; the positive
   stencil (its candidates Brookshaw's) is exact for a quadratic on a graded set. */
static void test_laplacians_gather_with_their_own_length(void **state) {
  (void)state;
  const size_t n = 300, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 23);
  double *lengths = malloc(n * sizeof *lengths), *f = malloc(n * sizeof *f), *lap = malloc(n * sizeof *lap);
  for (size_t i = 0; i < n; ++i) {
    lengths[i] = 0.05 + 0.1 * x[i * dim + 1];
    f[i] = x[i * dim] * x[i * dim] + 3 * x[i * dim] * x[i * dim + 1];
  }
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, lengths));
  ifpm_kernel *k;
  ifpm_approx *a = kernel_approx("sph", dim, 0.4, &k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_BROOKSHAW));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  for (size_t i = 0; i < n; ++i) {
    ifpm_kernel *own = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, lengths[i]);
    double sum = 0, scale = 0;
    for (size_t j = 0; j < n; ++j) {
      const double r[2] = {x[i * dim] - x[j * dim], x[i * dim + 1] - x[j * dim + 1]};
      const double r2 = r[0] * r[0] + r[1] * r[1];
      if (!(r2 > 0)) continue;
      double w, grad[2];
      IFPM_ASSERT_OK(ifpm_kernel_eval(own, r, &w, grad));
      const double weight = -2.0 / (double)n * (r[0] * grad[0] + r[1] * grad[1]) / r2;
      if (!(weight > 0)) continue;
      sum += weight * (f[j] - f[i]);
      scale += weight * fabs(f[j] - f[i]);
    }
    IFPM_ASSERT_NEAR(lap[i], sum, 1e-13 * fmax(scale, 1.0));
    ifpm_kernel_free(own);
  }
  ifpm_approx_free(a);
  ifpm_kernel_free(k);

  /* the positive stencil on FPM's automatic supports: exact for the quadratic (lap f = 2) on
     every row it flags consistent, and consistent on most */
  a = kernel_approx("fpm", dim, 0.4, &k);
  IFPM_ASSERT_OK(ifpm_particles_set_smoothing_lengths(p, NULL));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 9));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  unsigned *flags = malloc(n * sizeof *flags);
  IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, NULL, flags));
  size_t inconsistent = 0;
  for (size_t i = 0; i < n; ++i) {
    if (flags[i] & IFPM_FLAG_LAPLACIAN_INCONSISTENT) {
      ++inconsistent;
      continue;
    }
    IFPM_ASSERT_NEAR(lap[i], 2.0, 1e-8);
  }
  IFPM_ASSERT_AT_MOST(inconsistent, 50); /* 31 of 300 measured, rows at the box's faces */
  free(flags);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(lap);
  free(f);
  free(lengths);
  free(x);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_smoothing_lengths_are_checked),
      cmocka_unit_test(test_support_parameters_are_checked),
      cmocka_unit_test(test_equal_lengths_are_the_kernel),
      cmocka_unit_test(test_sph_gathers_with_its_own_length),
      cmocka_unit_test(test_graded_set_reproduces_linear_fields),
      cmocka_unit_test(test_automatic_supports_are_the_kth_distance),
      cmocka_unit_test(test_automatic_supports_on_a_subnormal_set),
      cmocka_unit_test(test_repair_touches_only_what_it_flags),
      cmocka_unit_test(test_volumes_from_density),
      cmocka_unit_test(test_targets_take_the_nearest_length),
      cmocka_unit_test(test_laplacians_gather_with_their_own_length),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
