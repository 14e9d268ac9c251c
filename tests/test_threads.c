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

/* Values and gradients at the first n of the positions (targets null) or at m targets, by a fresh
   approximator. */
static void fresh_apply(const char *method, int threads, size_t n, const double *targets, size_t m,
                        double *value, double *grad) {
  ifpm_particles *p = test_particles(DIM, n, positions, 1.0 / N);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 1.2 / sqrt((double)N));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), DIM, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads));
  IFPM_ASSERT_OK(targets ? ifpm_approx_init_targets(a, p, targets, m) : ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, grad));
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

/* One approximator initialised again and again (its plans are built in the memory of the one
   before, plan_memory.hpp): smaller, larger, at targets, on other thread counts, and once
   failing; every plan gives the bits of a fresh approximator's, and the failed init leaves the
   previous plan's. */
static void test_reinit_gives_the_bits_of_a_fresh_init(void **state) {
  (void)state;
  enum { STEPS = 7, TARGETS = 3000 };
  const size_t sizes[STEPS] = {N / 4, N, N, N / 4, N / 4, N, N};
  const int threads[STEPS] = {1, 2, 1, 1, 3, 2, 1};
  const int at_targets[STEPS] = {0, 0, 0, 0, 1, 0, 0};
  const int failing[STEPS] = {0, 0, 0, 1, 0, 0, 0};
  double *targets = malloc(TARGETS * DIM * sizeof *targets);
  for (size_t e = 0; e < TARGETS * DIM; ++e) targets[e] = positions[e] + 0.1 / sqrt((double)N);
  /* the sources of the failing init: a quarter of the set on a line, where no method has a
     gradient across it and strict mode refuses */
  double *line = malloc(N / 4 * DIM * sizeof *line);
  for (size_t i = 0; i < N / 4; ++i) line[2 * i] = positions[2 * i], line[2 * i + 1] = 0.5;
  double *value = malloc(N * sizeof *value), *grad = malloc(N * DIM * sizeof *grad);
  double *fresh_value = malloc(N * sizeof *value), *fresh_grad = malloc(N * DIM * sizeof *grad);
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 1.2 / sqrt((double)N));
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(methods[m]), DIM, k);
    size_t rows = 0;
    for (int step = 0; step < STEPS; ++step) {
      ifpm_particles *p = test_particles(DIM, sizes[step], failing[step] ? line : positions, 1.0 / N);
      IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads[step]));
      IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, failing[step]));
      if (failing[step]) {
        assert_int_equal(ifpm_approx_init(a, p), IFPM_ESING);
      } else {
        rows = at_targets[step] ? TARGETS : sizes[step];
        IFPM_ASSERT_OK(at_targets[step] ? ifpm_approx_init_targets(a, p, targets, TARGETS)
                                        : ifpm_approx_init(a, p));
        fresh_apply(methods[m], threads[step], sizes[step], at_targets[step] ? targets : NULL, rows,
                    fresh_value, fresh_grad);
      }
      /* after the failure, the plan (and fresh_*) are the step before's */
      assert_int_equal(ifpm_approx_size(a), rows);
      IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, grad));
      assert_memory_equal(value, fresh_value, rows * sizeof *value);
      assert_memory_equal(grad, fresh_grad, rows * DIM * sizeof *grad);
      ifpm_particles_free(p);
    }
    ifpm_approx_free(a);
    ifpm_kernel_free(k);
  }
  free(targets); free(line); free(value); free(grad); free(fresh_value); free(fresh_grad);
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
      cmocka_unit_test(test_reinit_gives_the_bits_of_a_fresh_init),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
