/* ifpm_approx_apply_laplacian: the positive stencil is exact for the Laplacian of quadratics
   and has nonnegative weights, converges at O(dx^2) on grids; SPH's is Brookshaw's sum;
   owned-first rows equal a full init's bit for bit; the lazily built stencil is built once
   whatever the number of concurrent callers; every error leaves lap untouched. */
#include <pthread.h>

#include "ifpm_test.h"


/* Distance of point x to the faces of [0, 1]^dim. */
static double to_faces(const double *x, size_t dim) {
  double distance = 1;
  for (size_t d = 0; d < dim; ++d) distance = fmin(distance, fmin(x[d], 1 - x[d]));
  return distance;
}

/* An approximator of method on the n points x (volume 1/n each), h = 1.2 mean spacings, with
   the Laplacian `laplacian`, initialised. */
static ifpm_approx *laplacian_approx(const char *method, size_t dim, size_t n, const double *x,
                                     int laplacian) {
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  ifpm_kernel *k =
      ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 * pow(1.0 / (double)n, 1.0 / (double)dim));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, k);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, laplacian));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  return a;
}

/* Every monomial of degree <= 2 (then every quadratic, by linearity): each consistent row
   gives its Laplacian to `tolerance` relative to the Laplacian of |x|^2 / dim (2), and every
   row at least `interior` from the faces is consistent but at most `allowed_inconsistent`. */
static void assert_exact_for_quadratics(const char *method, size_t dim, size_t n, const double *x,
                                        double interior, size_t allowed_inconsistent, double tolerance) {
  ifpm_approx *a = laplacian_approx(method, dim, n, x, IFPM_LAPLACIAN_POSITIVE);
  unsigned *flags = malloc(n * sizeof *flags);
  IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, NULL, flags));
  size_t interior_rows = 0, interior_inconsistent = 0;
  for (size_t i = 0; i < n; ++i)
    if (to_faces(&x[i * dim], dim) >= interior) {
      ++interior_rows;
      if (flags[i] & IFPM_FLAG_LAPLACIAN_INCONSISTENT) ++interior_inconsistent;
    }
  assert_true(interior_rows >= n / 20);
  IFPM_ASSERT_AT_MOST(interior_inconsistent, allowed_inconsistent);

  double *f = malloc(n * sizeof *f), *lap = malloc(n * sizeof *lap);
  double largest_error = 0;
  for (size_t a_axis = 0; a_axis <= dim; ++a_axis)          /* a_axis == dim: no factor */
    for (size_t b_axis = a_axis; b_axis <= dim; ++b_axis) { /* 1, x_a, x_a x_b */
      for (size_t i = 0; i < n; ++i) {
        const double xa = a_axis < dim ? x[i * dim + a_axis] : 1, xb = b_axis < dim ? x[i * dim + b_axis] : 1;
        f[i] = xa * xb;
      }
      const double exact = a_axis == b_axis && a_axis < dim ? 2.0 : 0.0;
      IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
      for (size_t i = 0; i < n; ++i)
        if (!(flags[i] & IFPM_FLAG_LAPLACIAN_INCONSISTENT)) {
          IFPM_ASSERT_NEAR(lap[i], exact, tolerance * 2.0);
          largest_error = fmax(largest_error, fabs(lap[i] - exact));
        }
    }
  print_message(
      "%s, %zuD, %zu points: largest error %.2g on quadratics, %zu of %zu interior rows inconsistent\n",
      method, dim, n, largest_error, interior_inconsistent, interior_rows);
  free(f);
  free(lap);
  free(flags);
  ifpm_approx_free(a);
}

static void positive_stencil_exact_for_quadratics_on_grids(void **state) {
  (void)state;
  /* sph takes the kernel's neighbours as fpm does (the same stencil): checked in 1D and 2D */
  const char *methods[] = {"fpm", "ifpm", "sph"};
  for (size_t dim = 1; dim <= 3; ++dim) {
    const size_t side = dim == 1 ? 41 : dim == 2 ? 15 : 7;
    size_t n;
    double *x = test_grid_points(dim, side, &n);
    /* On a grid the moments hold to rounding (measured error 1.3e-10 at most), and every row
       from 2 spacings in has a consistent stencil. */
    for (size_t m = 0; m < (dim < 3 ? 3u : 2u); ++m)
      assert_exact_for_quadratics(methods[m], dim, n, x, 2.0 / (double)(side - 1), 0, 1e-9);
    free(x);
  }
}

static void positive_stencil_exact_for_quadratics_on_random_sets(void **state) {
  (void)state;
  const size_t sizes[] = {0, 0, 600, 400};
  for (size_t dim = 2; dim <= 3; ++dim) {
    const size_t n = sizes[dim];
    double *x = test_random_points(n, dim, 1.0, 7 + dim);
    /* A row is consistent when its moments, in offsets scaled by the stencil's radius R, hold
       to 1e-8 (positive_stencil.cpp): for a quadratic of size 1 on [0, 1]^dim its error is then
       at most 1e-8 (1 + 2 |x| / R), 2.5e-7 at R = 3 mean spacings of 600 points. Rows 0.15 from the faces: at
       most 1% of them inconsistent (measured none). */
    assert_exact_for_quadratics("fpm", dim, n, x, 0.15, n / 100, 2e-7);
    assert_exact_for_quadratics("ifpm", dim, n, x, 0.15, n / 100, 2e-7);
    free(x);
  }
}

/* The weights, probed one particle at a time: lap(e_j)_i = w_ij >= 0 off the diagonal, and
   lap(e_i)_i = -diagonal_i, the diagonal ifpm_approx_laplacian_diagnostics() reports. */
static void assert_weights_nonnegative(const char *method, int laplacian, size_t dim, size_t n,
                                       const double *x) {
  ifpm_approx *a = laplacian_approx(method, dim, n, x, laplacian);
  double *f = calloc(n, sizeof *f), *lap = malloc(n * sizeof *lap), *diagonal = malloc(n * sizeof *diagonal);
  IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, diagonal, NULL));
  size_t positive_weights = 0;
  for (size_t j = 0; j < n; ++j) {
    f[j] = 1;
    IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
    f[j] = 0;
    for (size_t i = 0; i < n; ++i) {
      if (i == j) {
        IFPM_ASSERT_REL(-lap[i], diagonal[i], 1e-12, 1e-300);
        assert_true(diagonal[i] > 0);
      } else {
        assert_true(lap[i] >= 0);
        positive_weights += lap[i] > 0;
      }
    }
  }
  assert_true(positive_weights >= n * (dim + 1)); /* a real stencil, not an empty one */
  free(f);
  free(lap);
  free(diagonal);
  ifpm_approx_free(a);
}

static void weights_are_nonnegative(void **state) {
  (void)state;
  size_t n;
  double *grid = test_grid_points(2, 9, &n);
  double *random = test_random_points(120, 2, 1.0, 3);
  for (int laplacian = IFPM_LAPLACIAN_POSITIVE; laplacian <= IFPM_LAPLACIAN_BROOKSHAW; ++laplacian) {
    assert_weights_nonnegative("fpm", laplacian, 2, n, grid);
    assert_weights_nonnegative("ifpm", laplacian, 2, n, grid);
    assert_weights_nonnegative("sph", laplacian, 2, 120, random);
    assert_weights_nonnegative("ifpm", laplacian, 2, 120, random);
  }
  free(grid);
  free(random);
}

/* Largest Laplacian error of sin(pi x) sin(pi y) at least 0.25 from the faces of a side^2 grid. */
static double interior_error(const char *method, size_t side) {
  size_t n;
  double *x = test_grid_points(2, side, &n);
  ifpm_approx *a = laplacian_approx(method, 2, n, x, IFPM_LAPLACIAN_AUTO);
  double *f = malloc(n * sizeof *f), *lap = malloc(n * sizeof *lap);
  for (size_t i = 0; i < n; ++i) f[i] = sin(M_PI * x[2 * i]) * sin(M_PI * x[2 * i + 1]);
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  double error = 0;
  for (size_t i = 0; i < n; ++i)
    if (to_faces(&x[2 * i], 2) >= 0.25) error = fmax(error, fabs(lap[i] + 2 * M_PI * M_PI * f[i]));
  free(f);
  free(lap);
  free(x);
  ifpm_approx_free(a);
  return error / (2 * M_PI * M_PI);
}

static void second_order_on_grids(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm"};
  for (size_t m = 0; m < 2; ++m) {
    const double coarse = interior_error(methods[m], 17), fine = interior_error(methods[m], 33);
    const double order = log2(coarse / fine);
    print_message("%s: interior Laplacian error %.4g -> %.4g, order %.2f\n", methods[m], coarse, fine, order);
    assert_true(order > 1.8);
    assert_true(fine < 1e-2);
  }
}

/* SPH's default is Brookshaw's sum, lap_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,
   recomputed here from ifpm_kernel_eval over every pair; no row is flagged. */
static void sph_default_is_brookshaw(void **state) {
  (void)state;
  enum { N = 300, DIM = 2 };
  double *x = test_random_points(N, DIM, 1.0, 11);
  double volumes[N], u[N], lap[N];
  uint64_t seed = 5;
  for (size_t i = 0; i < N; ++i)
    volumes[i] = (0.5 + test_uniform(&seed)) / N, u[i] = cos(3 * x[2 * i]) + x[2 * i + 1];
  ifpm_particles *p = test_particles(DIM, N, x, 0);
  IFPM_ASSERT_OK(ifpm_particles_set_volumes(p, volumes));
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_wendland_c2, DIM, 1.3 / sqrt((double)N));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_sph, DIM, k);
  double laplacian = -1;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_LAPLACIAN, &laplacian));
  IFPM_ASSERT_NEAR(laplacian, IFPM_LAPLACIAN_AUTO, 0);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, u, lap));
  unsigned flags[N];
  IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, NULL, flags));
  for (size_t i = 0; i < N; ++i) {
    double expected = 0, scale = 0;
    for (size_t j = 0; j < N; ++j) {
      const double r[2] = {x[2 * i] - x[2 * j], x[2 * i + 1] - x[2 * j + 1]};
      const double r2 = r[0] * r[0] + r[1] * r[1];
      double w, grad[2];
      if (j == i) continue;
      IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, grad));
      const double term = 2 * volumes[j] * (u[i] - u[j]) * (r[0] * grad[0] + r[1] * grad[1]) / r2;
      expected += term, scale += fabs(term);
    }
    IFPM_ASSERT_NEAR(lap[i], expected, 1e-13 * scale + 1e-300);
    assert_int_equal(flags[i], 0);
  }
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
}

/* IFPM_PARAM_LAPLACIAN takes effect at the next init, as every parameter does, even when the
   stencil is first built after the change. */
static void the_setting_takes_effect_at_init(void **state) {
  (void)state;
  size_t n;
  double *x = test_grid_points(2, 9, &n);
  double *f = malloc(n * sizeof *f), *brookshaw = malloc(n * sizeof *brookshaw),
         *lap = malloc(n * sizeof *lap);
  for (size_t i = 0; i < n; ++i) f[i] = x[2 * i] * x[2 * i] + x[2 * i + 1];
  ifpm_approx *reference = laplacian_approx("sph", 2, n, x, IFPM_LAPLACIAN_BROOKSHAW);
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(reference, f, brookshaw));
  ifpm_approx *a = laplacian_approx("sph", 2, n, x, IFPM_LAPLACIAN_AUTO); /* Brookshaw's for sph */
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_POSITIVE));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap)); /* built now, as planned at init */
  assert_memory_equal(lap, brookshaw, n * sizeof *lap);
  ifpm_particles *p = test_particles(2, n, x, 1.0 / (double)n);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  IFPM_ASSERT_NEAR(lap[4 * 9 + 4], 2.0, 1e-9); /* the positive stencil: exact at the centre */
  assert_true(fabs(brookshaw[4 * 9 + 4] - 2.0) > 1e-6);
  ifpm_particles_free(p);
  ifpm_approx_free(a);
  ifpm_approx_free(reference);
  free(f);
  free(brookshaw);
  free(lap);
  free(x);
}

/* Owned particles first: the m rows of init_targets(sources, NULL, m) are a full init's, bit
   for bit (the first m particles' stencils are built on the same sources). */
static void owned_first_rows_equal_a_full_init(void **state) {
  (void)state;
  enum { N = 400, M = 250, DIM = 2 };
  double *x = test_random_points(N, DIM, 1.0, 21);
  double f[N], full[N], owned[N], full_diagonal[N], owned_diagonal[N];
  for (size_t i = 0; i < N; ++i) f[i] = exp(x[2 * i]) * sin(2 * x[2 * i + 1]);
  const char *methods[] = {"sph", "fpm", "ifpm"};
  for (size_t m = 0; m < 3; ++m)
    for (int laplacian = IFPM_LAPLACIAN_AUTO; laplacian <= IFPM_LAPLACIAN_BROOKSHAW; ++laplacian) {
      if (laplacian == IFPM_LAPLACIAN_HESSIAN_TRACE) continue; /* order 2 only */
      ifpm_approx *a = laplacian_approx(methods[m], DIM, N, x, laplacian);
      IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, full));
      IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, full_diagonal, NULL));
      ifpm_particles *p = test_particles(DIM, N, x, 1.0 / N);
      IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, NULL, M));
      assert_int_equal(ifpm_approx_size(a), M);
      owned[M] = 12345;
      IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, owned));
      IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, owned_diagonal, NULL));
      assert_memory_equal(owned, full, M * sizeof(double));
      assert_memory_equal(owned_diagonal, full_diagonal, M * sizeof(double));
      assert_true(owned[M] == 12345); /* m rows written, no more */
      ifpm_particles_free(p);
      ifpm_approx_free(a);
    }
  free(x);
}

/* Several threads call apply_laplacian on a fresh plan at once: one builds the stencil, and
   every caller gets the result of a plan built and applied on one thread, bit for bit. */
enum { THREADED_N = 4500, CALLERS = 4 };
static const double *threaded_field;

typedef struct {
  const ifpm_approx *approx;
  double *lap;
  int status;
} caller;

static void *apply_laplacian_in_thread(void *arg) {
  caller *c = arg;
  for (int repeat = 0; repeat < 3 && c->status == IFPM_SUCCESS; ++repeat)
    c->status = ifpm_approx_apply_laplacian(c->approx, threaded_field, c->lap);
  return NULL;
}

static void concurrent_first_calls_agree(void **state) {
  (void)state;
  double *x = test_random_points(THREADED_N, 2, 1.0, 31);
  double *f = malloc(THREADED_N * sizeof *f), *reference = malloc(THREADED_N * sizeof *reference);
  for (size_t i = 0; i < THREADED_N; ++i) f[i] = sin(3 * x[2 * i]) * x[2 * i + 1];
  threaded_field = f;
  const struct {
    const char *method;
    int laplacian;
  } cases[] = {{"ifpm", IFPM_LAPLACIAN_POSITIVE}, {"sph", IFPM_LAPLACIAN_BROOKSHAW}};
  for (size_t c = 0; c < 2; ++c) {
    ifpm_approx *serial = laplacian_approx(cases[c].method, 2, THREADED_N, x, cases[c].laplacian);
    IFPM_ASSERT_OK(ifpm_approx_set_param(serial, IFPM_PARAM_THREADS, 1));
    ifpm_particles *p = test_particles(2, THREADED_N, x, 1.0 / THREADED_N);
    IFPM_ASSERT_OK(ifpm_approx_init(serial, p));
    IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(serial, f, reference));

    ifpm_approx *shared = laplacian_approx(cases[c].method, 2, THREADED_N, x, cases[c].laplacian);
    IFPM_ASSERT_OK(ifpm_approx_set_param(shared, IFPM_PARAM_THREADS, 2));
    IFPM_ASSERT_OK(ifpm_approx_init(shared, p)); /* a fresh plan: no stencil yet */
    caller callers[CALLERS];
    pthread_t threads[CALLERS];
    for (int t = 0; t < CALLERS; ++t) {
      callers[t] = (caller){shared, malloc(THREADED_N * sizeof(double)), IFPM_SUCCESS};
      assert_int_equal(pthread_create(&threads[t], NULL, apply_laplacian_in_thread, &callers[t]), 0);
    }
    for (int t = 0; t < CALLERS; ++t) assert_int_equal(pthread_join(threads[t], NULL), 0);
    for (int t = 0; t < CALLERS; ++t) {
      IFPM_ASSERT_OK(callers[t].status);
      assert_memory_equal(callers[t].lap, reference, THREADED_N * sizeof(double));
      free(callers[t].lap);
    }
    ifpm_particles_free(p);
    ifpm_approx_free(serial);
    ifpm_approx_free(shared);
  }
  free(reference);
  free(f);
  free(x);
}

/* Every error: a code, a message naming the function, lap untouched. */
static void assert_untouched(const double *lap, size_t n) {
  for (size_t i = 0; i < n; ++i) assert_true(lap[i] == -7.0);
}

static void errors_leave_lap_untouched(void **state) {
  (void)state;
  enum { N = 64, DIM = 2 };
  size_t n;
  double *x = test_grid_points(DIM, 8, &n);
  assert_int_equal(n, N);
  double f[N], lap[N];
  unsigned flags[N];
  for (size_t i = 0; i < N; ++i) f[i] = x[2 * i] * x[2 * i + 1], lap[i] = -7.0;
  ifpm_particles *p = test_particles(DIM, N, x, 1.0 / N);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 0.2);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, DIM, k);

  assert_int_equal(ifpm_approx_apply_laplacian(NULL, f, lap), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "ifpm_approx_apply_laplacian"));
  assert_int_equal(ifpm_approx_apply_laplacian(a, f, lap), IFPM_ESTATE); /* before init */
  assert_int_equal(ifpm_approx_laplacian_diagnostics(a, NULL, flags), IFPM_ESTATE);
  assert_int_equal(ifpm_approx_laplacian_diagnostics(NULL, NULL, NULL), IFPM_EINVAL);

  /* HESSIAN_TRACE is for order 2 only; values that are no ifpm_laplacian */
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_HESSIAN_TRACE), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "order 2 only"));
  const double bad_values[] = {-1, 1.5, 4, NAN, INFINITY};
  for (size_t v = 0; v < sizeof bad_values / sizeof bad_values[0]; ++v)
    assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, bad_values[v]), IFPM_EINVAL);
  double value = -1;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_LAPLACIAN, &value));
  IFPM_ASSERT_NEAR(value, IFPM_LAPLACIAN_AUTO, 0); /* refused values change nothing */
  /* Brookshaw's form needs a kernel: IFPM without one refuses it */
  ifpm_approx *no_kernel = ifpm_approx_alloc(ifpm_approx_ifpm, DIM, NULL);
  assert_int_equal(ifpm_approx_set_param(no_kernel, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_BROOKSHAW),
                   IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "needs a kernel"));
  ifpm_approx_free(no_kernel);

  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_apply_laplacian(a, NULL, lap), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply_laplacian(a, f, NULL), IFPM_EINVAL);
  f[5] = NAN;
  assert_int_equal(ifpm_approx_apply_laplacian(a, f, lap), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "f[5] is NaN"));
  f[5] = DBL_MAX; /* the Laplacian of this field would overflow */
  assert_int_equal(ifpm_approx_apply_laplacian(a, f, lap), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "overflow"));
  f[5] = 0;
  assert_untouched(lap, N);

  /* A plan at points that are no particles has no Laplacian */
  const double targets[] = {0.31, 0.47, 0.52, 0.5};
  IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, targets, 2));
  assert_int_equal(ifpm_approx_apply_laplacian(a, f, lap), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "defined at particles only"));
  assert_int_equal(ifpm_approx_laplacian_diagnostics(a, NULL, flags), IFPM_EINVAL);
  assert_untouched(lap, N);
  /* ... and a full init afterwards has one again */
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  for (size_t i = 0; i < N; ++i) assert_true(isfinite(lap[i]));

  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
}

/* test_laplacian [--only PATTERN]: suite 'threads' (and so ThreadSanitizer) runs only the
   concurrent calls. */
int main(int argc, char **argv) {
  if (argc == 3 && strcmp(argv[1], "--only") == 0)
    cmocka_set_test_filter(argv[2]);
  else if (argc != 1) {
    fprintf(stderr, "usage: %s [--only PATTERN]\n", argv[0]);
    return 2;
  }
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(positive_stencil_exact_for_quadratics_on_grids),
      cmocka_unit_test(positive_stencil_exact_for_quadratics_on_random_sets),
      cmocka_unit_test(weights_are_nonnegative),
      cmocka_unit_test(second_order_on_grids),
      cmocka_unit_test(sph_default_is_brookshaw),
      cmocka_unit_test(the_setting_takes_effect_at_init),
      cmocka_unit_test(owned_first_rows_equal_a_full_init),
      cmocka_unit_test(concurrent_first_calls_agree),
      cmocka_unit_test(errors_leave_lap_untouched),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
