/* Threads: results are bitwise identical for any thread count, one const approximator can be
   applied from several threads at once, and each thread has its own last error.

   The library's threads (IFPM_PARAM_THREADS) are OpenMP's, and tests/meson.build compiles this
   program with the OpenMP the library was built with. Without it the library accepts a thread
   count and runs on the caller, so a comparison of thread counts cannot fail: those cases say
   so and skip, and a skip fails make check (tools/test_summary.py). The concurrent callers are
   this program's own threads, whose calls are counted. */
#define _POSIX_C_SOURCE 200809L /* pthread_barrier_t under -std=c11 */
#include <pthread.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "ifpm_test.h"

enum { N = 20000, DIM = 2, CALLERS = 4, REPEATS = 5 };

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

/* A case that compares thread counts up to `most` goes on only where they differ: an OpenMP
   build whose runtime gives teams of 2 .. most threads (OMP_THREAD_LIMIT=1 or OMP_DYNAMIC
   could give one, and the library's teams with it). Elsewhere it skips, with the reason. */
static void require_teams_up_to(int most) {
#ifdef _OPENMP
  for (int threads = 2; threads <= most; ++threads) {
    int team = 0;
#pragma omp parallel num_threads(threads)
    {
#pragma omp single
      team = omp_get_num_threads();
    }
    if (team != threads)
      fail_msg("OpenMP ran num_threads(%d) on %d threads: the thread counts compared would not differ", threads,
               team);
  }
#else
  (void)most;
  print_message("SKIPPED: built without OpenMP, IFPM_PARAM_THREADS is ignored and every thread count runs on "
                "the caller, so comparing thread counts cannot fail\n");
  skip();
#endif
}

/* The fixture of this program: method on the N positions, h = 1.2 mean spacings. */
static test_setup setup_of(const char *method, int threads) {
  return (test_setup){.method = method, .dim = DIM, .h = 1.2 / sqrt((double)N), .threads = threads,
                      .n = N, .x = positions, .volume = 1.0 / N};
}

static void run(const char *method, int threads, double *value, double *grad) {
  ifpm_approx *a = test_fixture(setup_of(method, threads));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, grad));
  ifpm_approx_free(a);
}

static void test_bitwise_identical_for_any_thread_count(void **state) {
  (void)state;
  require_teams_up_to(3);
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

/* A caller of apply from a thread of its own: every caller waits at the barrier until all are
   there, so that the CALLERS threads are alive and applying together, then applies REPEATS
   times (or until one fails) and counts its applies. */
typedef struct {
  const ifpm_approx *approx;
  pthread_barrier_t *start;
  double *value, *grad;
  int status, applies;
} caller;

static void *apply_in_thread(void *arg) {
  caller *c = arg;
  pthread_barrier_wait(c->start);
  for (int repeat = 0; repeat < REPEATS && c->status == IFPM_SUCCESS; ++repeat, ++c->applies)
    c->status = ifpm_approx_apply(c->approx, field, c->value, c->grad);
  return NULL;
}

static void test_concurrent_apply_of_a_const_approximator(void **state) {
  (void)state;
  ifpm_approx *a = test_fixture(setup_of("fpm", 1));
  double *reference_value = malloc(N * sizeof(double)), *reference_grad = malloc(N * DIM * sizeof(double));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, reference_value, reference_grad));
  caller callers[CALLERS];
  pthread_t threads[CALLERS];
  pthread_barrier_t start;
  assert_int_equal(pthread_barrier_init(&start, NULL, CALLERS), 0);
  for (int t = 0; t < CALLERS; ++t) {
    callers[t] = (caller){a, &start, malloc(N * sizeof(double)), malloc(N * DIM * sizeof(double)), IFPM_SUCCESS, 0};
    assert_int_equal(pthread_create(&threads[t], NULL, apply_in_thread, &callers[t]), 0);
  }
  for (int t = 0; t < CALLERS; ++t) {
    assert_int_equal(pthread_join(threads[t], NULL), 0);
    IFPM_ASSERT_OK(callers[t].status);
    assert_int_equal(callers[t].applies, REPEATS);
    assert_memory_equal(callers[t].value, reference_value, N * sizeof(double));
    assert_memory_equal(callers[t].grad, reference_grad, N * DIM * sizeof(double));
    free(callers[t].value);
    free(callers[t].grad);
  }
  pthread_barrier_destroy(&start);
#ifdef _OPENMP
  /* Callers on an OpenMP team, as a program that applies from its own parallel region: each
     thread number of the team records its call (the library's region inside is nested). */
  double *value = malloc(CALLERS * N * sizeof *value), *grad = malloc(CALLERS * N * DIM * sizeof *grad);
  int status[CALLERS], called[CALLERS] = {0}, team = 0;
#pragma omp parallel num_threads(CALLERS)
  {
    const int t = omp_get_thread_num();
#pragma omp single
    team = omp_get_num_threads();
    status[t] = ifpm_approx_apply(a, field, value + (size_t)t * N, grad + (size_t)t * N * DIM);
    called[t] = 1;
  }
  assert_int_equal(team, CALLERS);
  for (int t = 0; t < CALLERS; ++t) {
    if (!called[t]) fail_msg("thread %d of the team made no call", t);
    IFPM_ASSERT_OK(status[t]);
    assert_memory_equal(value + (size_t)t * N, reference_value, N * sizeof(double));
    assert_memory_equal(grad + (size_t)t * N * DIM, reference_grad, N * DIM * sizeof(double));
  }
  free(value);
  free(grad);
#endif
  free(reference_value);
  free(reference_grad);
  ifpm_approx_free(a);
}

/* Values and gradients at the first n of the positions (targets null) or at m targets, by a fresh
   approximator. */
static void fresh_apply(const char *method, int threads, size_t n, const double *targets, size_t m,
                        double *value, double *grad) {
  test_setup fresh = setup_of(method, threads);
  fresh.n = n, fresh.targets = targets, fresh.m = m;
  ifpm_approx *a = test_fixture(fresh);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, grad));
  ifpm_approx_free(a);
}

/* One approximator initialised again and again (its plans are built in the memory of the one
   before, plan_memory.hpp): smaller, larger, at targets, on other thread counts, and once
   failing; every plan gives the bits of a fresh approximator's, and the failed init leaves the
   previous plan's. (Without OpenMP the thread counts are all one, and the case still tests the
   re-inits.) */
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
    ifpm_approx *a = test_fixture_alloc(setup_of(methods[m], 0));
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
  }
  free(targets); free(line); free(value); free(grad); free(fresh_value); free(fresh_grad);
}

/* ifpm_last_error and ifpm_last_errno are per thread: a second thread starts with no error of
   its own, its failure gives it its own code and message, and the first thread's stay as
   they were. */
typedef struct {
  int errno_before;
  const ifpm_particles *returned;
  int errno_after;
  char message[256];
} failure_in_thread;

static void *fail_in_thread(void *arg) {
  failure_in_thread *t = arg;
  t->errno_before = ifpm_last_errno();
  t->returned = ifpm_particles_alloc(9, 1);
  t->errno_after = ifpm_last_errno();
  snprintf(t->message, sizeof t->message, "%s", ifpm_last_error());
  return NULL;
}

static void test_last_error_is_thread_local(void **state) {
  (void)state;
  double x[2] = {0.5, NAN};
  ifpm_particles *p = ifpm_particles_alloc(DIM, 1);
  assert_int_equal(ifpm_particles_set_positions(p, x), IFPM_EDOM);
  ifpm_particles_free(p);
  char before[256];
  snprintf(before, sizeof before, "%s", ifpm_last_error());
  assert_non_null(strstr(before, "ifpm_particles_set_positions: x[2*0+1] is NaN"));
  failure_in_thread other = {-1, NULL, -1, ""};
  pthread_t thread;
  assert_int_equal(pthread_create(&thread, NULL, fail_in_thread, &other), 0);
  assert_int_equal(pthread_join(thread, NULL), 0);
  assert_int_equal(other.errno_before, IFPM_SUCCESS); /* this thread's EDOM is not its */
  assert_null(other.returned);
  assert_int_equal(other.errno_after, IFPM_EINVAL);
  assert_string_equal(other.message, "ifpm_particles_alloc: dim is 9, must be 1, 2 or 3");
  assert_int_equal(ifpm_last_errno(), IFPM_EDOM);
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
