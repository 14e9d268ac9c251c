/* ifpm_approx_apply_many: k fields in one pass equal k separate applies bit for bit, a
   velocity field gives its gradient tensor, two threads give one thread's bytes, and bad input
   writes nothing. The comparison of thread counts needs the library's OpenMP, which
   tests/meson.build compiles this program with: without it, two threads run as one, and that
   case says so and skips (a skip fails make check). */
#ifdef _OPENMP
#include <omp.h>
#endif

#include "ifpm_test.h"

static const char *const methods[] = {"sph", "fpm", "ifpm"};

/* An approximator of method on n random particles in [0, 1)^dim, h = h_factor spacings. */
static ifpm_approx *random_approx(const char *method, size_t dim, size_t n, double h_factor, int threads,
                                  double **x_out) {
  double *x = test_random_points(n, dim, 1.0, 1000 + dim);
  const double spacing = pow(1.0 / (double)n, 1.0 / (double)dim);
  ifpm_approx *a = test_fixture((test_setup){.method = method, .dim = dim, .h = h_factor * spacing,
                                             .threads = threads, .n = n, .x = x,
                                             .volume = pow(spacing, (double)dim)});
  if (x_out) *x_out = x;
  else free(x);
  return a;
}

/* k fields (k = 1 .. 9: one chunk, a full chunk, chunks and a remainder) against k applies,
   compared as bytes, for every method and dimension. */
static void test_equals_separate_applies_bit_for_bit(void **state) {
  (void)state;
  const size_t n = 600;
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int m = 0; m < 3; ++m) {
      double *x;
      ifpm_approx *a = random_approx(methods[m], dim, n, 1.2, 1, &x);
      for (size_t k = 1; k <= 9; ++k) {
        double *f = malloc(n * k * sizeof *f), *value = malloc(n * k * sizeof *value);
        double *grad = malloc(n * k * dim * sizeof *grad);
        double *one_f = malloc(n * sizeof *one_f), *one_value = malloc(n * sizeof *one_value);
        double *one_grad = malloc(n * dim * sizeof *one_grad);
        for (size_t i = 0; i < n; ++i)
          for (size_t c = 0; c < k; ++c)
            f[i * k + c] = sin(3.0 * x[i * dim] + (double)c) + (double)c * x[i * dim + dim - 1];
        IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value, grad));
        for (size_t c = 0; c < k; ++c) {
          for (size_t i = 0; i < n; ++i) one_f[i] = f[i * k + c];
          IFPM_ASSERT_OK(ifpm_approx_apply(a, one_f, one_value, one_grad));
          for (size_t i = 0; i < n; ++i) {
            if (memcmp(&value[i * k + c], &one_value[i], sizeof(double)) != 0)
              fail_msg("%s %zuD k=%zu field %zu: value[%zu] %.17g, single apply %.17g", methods[m], dim, k, c,
                       i, value[i * k + c], one_value[i]);
            if (memcmp(&grad[(i * k + c) * dim], &one_grad[i * dim], dim * sizeof(double)) != 0)
              fail_msg("%s %zuD k=%zu field %zu: grad of particle %zu differs from a single apply", methods[m],
                       dim, k, c, i);
          }
        }
        free(f), free(value), free(grad), free(one_f), free(one_value), free(one_grad);
      }
      ifpm_approx_free(a);
      free(x);
    }
}

/* v = A x + b, stored v[i*dim + c], applied with k = dim: FPM and IFPM give the tensor A at every
   particle (linear fields are exact). h = 2.5 spacings, so that no random particle is alone in
   its support. */
static void test_velocity_gradient_tensor(void **state) {
  (void)state;
  const double A[3][3] = {{1.0, -2.0, 0.5}, {3.0, 0.25, -1.0}, {-0.5, 2.0, 4.0}}, b[3] = {0.1, -0.2, 0.3};
  const size_t n = 500;
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int m = 1; m < 3; ++m) {
      double *x;
      ifpm_approx *a = random_approx(methods[m], dim, n, 2.5, 1, &x);
      double *v = malloc(n * dim * sizeof *v), *value = malloc(n * dim * sizeof *value);
      double *grad = malloc(n * dim * dim * sizeof *grad);
      for (size_t i = 0; i < n; ++i)
        for (size_t c = 0; c < dim; ++c) {
          v[i * dim + c] = b[c];
          for (size_t d = 0; d < dim; ++d) v[i * dim + c] += A[c][d] * x[i * dim + d];
        }
      IFPM_ASSERT_OK(ifpm_approx_apply_many(a, dim, v, value, grad));
      unsigned *flags = malloc(n * sizeof *flags);
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
      for (size_t i = 0; i < n; ++i) {
        if (flags[i] & IFPM_FLAG_REDUCED_ORDER) fail_msg("%s %zuD: particle %zu is REDUCED_ORDER", methods[m], dim, i);
        for (size_t c = 0; c < dim; ++c) {
          IFPM_ASSERT_NEAR(value[i * dim + c], v[i * dim + c], 1e-11);
          /* slopes of O(1) from offsets of O(spacing): rounding ~ eps cond / spacing, cond <= 1e4 */
          for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(grad[(i * dim + c) * dim + d], A[c][d], 1e-10);
        }
      }
      free(flags), free(v), free(value), free(grad), free(x);
      ifpm_approx_free(a);
    }
}

/* Two threads over several blocks give the same bytes as one thread, on an OpenMP runtime that
   gives a team of two (OMP_THREAD_LIMIT=1 would make the two one). */
static void test_two_threads_equal_one(void **state) {
  (void)state;
#ifdef _OPENMP
  int team = 0;
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    team = omp_get_num_threads();
  }
  if (team != 2) fail_msg("OpenMP ran num_threads(2) on %d threads: two threads would be one", team);
#else
  print_message("SKIPPED: built without OpenMP, IFPM_PARAM_THREADS is ignored and two threads run as one, so "
                "comparing them cannot fail\n");
  skip();
#endif
  const size_t n = 5000, dim = 2, k = 3;
  double *x;
  ifpm_approx *one = random_approx("fpm", dim, n, 1.2, 1, &x);
  ifpm_approx *two = random_approx("fpm", dim, n, 1.2, 2, NULL);
  double *f = malloc(n * k * sizeof *f);
  for (size_t e = 0; e < n * k; ++e) f[e] = cos(5.0 * x[(e / k) * dim + (e % 2)] + (double)(e % k));
  double *value1 = malloc(n * k * sizeof(double)), *value2 = malloc(n * k * sizeof(double));
  double *grad1 = malloc(n * k * dim * sizeof(double)), *grad2 = malloc(n * k * dim * sizeof(double));
  IFPM_ASSERT_OK(ifpm_approx_apply_many(one, k, f, value1, grad1));
  IFPM_ASSERT_OK(ifpm_approx_apply_many(two, k, f, value2, grad2));
  assert_memory_equal(value1, value2, n * k * sizeof(double));
  assert_memory_equal(grad1, grad2, n * k * dim * sizeof(double));
  free(f), free(value1), free(value2), free(grad1), free(grad2), free(x);
  ifpm_approx_free(one);
  ifpm_approx_free(two);
}

/* value or grad may be NULL without changing the other (on two threads where there are two). */
static void test_null_outputs(void **state) {
  (void)state;
  const size_t n = 5000, dim = 2, k = 3;
  double *x;
  ifpm_approx *a = random_approx("fpm", dim, n, 1.2, 2, &x);
  double *f = malloc(n * k * sizeof *f);
  for (size_t e = 0; e < n * k; ++e) f[e] = cos(5.0 * x[(e / k) * dim + (e % 2)] + (double)(e % k));
  double *value1 = malloc(n * k * sizeof(double)), *value2 = calloc(n * k, sizeof(double));
  double *grad1 = malloc(n * k * dim * sizeof(double)), *grad2 = calloc(n * k * dim, sizeof(double));
  IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value1, grad1));
  IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value2, NULL));
  IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, NULL, grad2));
  assert_memory_equal(value1, value2, n * k * sizeof(double));
  assert_memory_equal(grad1, grad2, n * k * dim * sizeof(double));
  free(f), free(value1), free(value2), free(grad1), free(grad2), free(x);
  ifpm_approx_free(a);
}

/* Every error condition, provoked, with value and grad left untouched. */
static void test_errors_write_nothing(void **state) {
  (void)state;
  const size_t n = 50, dim = 2, k = 2;
  ifpm_approx *a = random_approx("ifpm", dim, n, 1.2, 1, NULL);
  double f[100], value[100], grad[200], sentinel_value[100], sentinel_grad[200];
  for (size_t e = 0; e < n * k; ++e) f[e] = (double)e;
  for (size_t e = 0; e < n * k; ++e) value[e] = sentinel_value[e] = -7.25;
  for (size_t e = 0; e < n * k * dim; ++e) grad[e] = sentinel_grad[e] = 9.5;
#define ASSERT_UNTOUCHED()                                      \
  do {                                                          \
    assert_memory_equal(value, sentinel_value, sizeof value);   \
    assert_memory_equal(grad, sentinel_grad, sizeof grad);      \
  } while (0)
  assert_int_equal(ifpm_approx_apply_many(a, 0, f, value, grad), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "k is 0"));
  ASSERT_UNTOUCHED();
  assert_int_equal(ifpm_approx_apply_many(NULL, k, f, value, grad), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply_many(a, k, NULL, value, grad), IFPM_EINVAL);
  ASSERT_UNTOUCHED();
  assert_int_equal(ifpm_approx_apply_many(a, SIZE_MAX / 2, f, value, grad), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "overflow size_t"));
  ASSERT_UNTOUCHED();
  f[2 * k + 1] = NAN;
  assert_int_equal(ifpm_approx_apply_many(a, k, f, value, grad), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "f[5]"));
  ASSERT_UNTOUCHED();
  f[2 * k + 1] = DBL_MAX;
  assert_int_equal(ifpm_approx_apply_many(a, k, f, value, grad), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "overflow"));
  ASSERT_UNTOUCHED();
  ifpm_approx *fresh = ifpm_approx_alloc(ifpm_approx_ifpm, dim, NULL);
  assert_int_equal(ifpm_approx_apply_many(fresh, k, f, value, grad), IFPM_ESTATE);
  ASSERT_UNTOUCHED();
#undef ASSERT_UNTOUCHED
  ifpm_approx_free(fresh);
  ifpm_approx_free(a);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_equals_separate_applies_bit_for_bit),
      cmocka_unit_test(test_velocity_gradient_tensor),
      cmocka_unit_test(test_two_threads_equal_one),
      cmocka_unit_test(test_null_outputs),
      cmocka_unit_test(test_errors_write_nothing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
