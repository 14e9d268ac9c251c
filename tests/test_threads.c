/* Threads: results are bitwise identical for any thread count, and one const approximator can
   be applied from several threads at once. */
#include <pthread.h>

#include "ifpm_test.h"

enum { N = 20000, DIM = 2, CALLERS = 4 };

static double *positions, *field;

static int setup(void **state) {
  (void)state;
  positions = test_random_points(N, DIM, 1.0, 99);
  field = malloc(N * sizeof *field);
  for (size_t i = 0; i < N; ++i)
    field[i] = exp(positions[2 * i]) * sin(4 * positions[2 * i + 1]);
  return 0;
}

static int teardown(void **state) {
  (void)state;
  free(positions);
  free(field);
  return 0;
}

static void run(const char *method, int threads, double *value, double *grad) {
  ifpm_particles *p = test_particles(DIM, N, positions, 1.0 / N);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 1.2 / sqrt((double)N));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), DIM, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, grad));
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

static void test_bitwise_identical_for_any_thread_count(void **state) {
  (void)state;
  const char *methods[] = {"sph", "fpm", "ifpm"};
  double *v1 = malloc(N * sizeof *v1), *g1 = malloc(N * DIM * sizeof *g1);
  double *vt = malloc(N * sizeof *vt), *gt = malloc(N * DIM * sizeof *gt);
  for (int m = 0; m < 3; ++m) {
    run(methods[m], 1, v1, g1);
    for (int threads = 2; threads <= 3; ++threads) {
      run(methods[m], threads, vt, gt);
      assert_memory_equal(v1, vt, N * sizeof *v1);
      assert_memory_equal(g1, gt, N * DIM * sizeof *g1);
    }
  }
  free(v1); free(g1); free(vt); free(gt);
}

typedef struct {
  const ifpm_approx *approx;
  double *value, *grad;
  int status;
} caller;

static void *apply_in_thread(void *arg) {
  caller *c = arg;
  for (int repeat = 0; repeat < 5 && c->status == IFPM_SUCCESS; ++repeat)
    c->status = ifpm_approx_apply(c->approx, field, c->value, c->grad);
  return NULL;
}

static void test_concurrent_apply_of_a_const_approximator(void **state) {
  (void)state;
  ifpm_particles *p = test_particles(DIM, N, positions, 1.0 / N);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 1.2 / sqrt((double)N));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, DIM, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double *reference_value = malloc(N * sizeof(double)), *reference_grad = malloc(N * DIM * sizeof(double));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, reference_value, reference_grad));
  caller callers[CALLERS];
  pthread_t threads[CALLERS];
  for (int t = 0; t < CALLERS; ++t) {
    callers[t] = (caller){a, malloc(N * sizeof(double)), malloc(N * DIM * sizeof(double)), IFPM_SUCCESS};
    assert_int_equal(pthread_create(&threads[t], NULL, apply_in_thread, &callers[t]), 0);
  }
  for (int t = 0; t < CALLERS; ++t) {
    assert_int_equal(pthread_join(threads[t], NULL), 0);
    assert_int_equal(callers[t].status, IFPM_SUCCESS);
    assert_memory_equal(callers[t].value, reference_value, N * sizeof(double));
    assert_memory_equal(callers[t].grad, reference_grad, N * DIM * sizeof(double));
    free(callers[t].value);
    free(callers[t].grad);
  }
  free(reference_value);
  free(reference_grad);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

/* ifpm_last_error is per thread: an error in one thread leaves another's message alone. */
static void *fail_in_thread(void *arg) {
  (void)arg;
  ifpm_particles_alloc(9, 1);
  return NULL;
}

static void test_last_error_is_thread_local(void **state) {
  (void)state;
  assert_null(ifpm_kernel_type_by_name("no-such-kernel"));
  char before[256];
  snprintf(before, sizeof before, "%s", ifpm_last_error());
  pthread_t thread;
  assert_int_equal(pthread_create(&thread, NULL, fail_in_thread, NULL), 0);
  assert_int_equal(pthread_join(thread, NULL), 0);
  assert_string_equal(ifpm_last_error(), before);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_bitwise_identical_for_any_thread_count),
      cmocka_unit_test(test_concurrent_apply_of_a_const_approximator),
      cmocka_unit_test(test_last_error_is_thread_local),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
