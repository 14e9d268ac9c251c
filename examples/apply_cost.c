/* apply_cost: what apply_many's k fields in one pass and a plan of order 2 cost (doc/benchmarks.md).
 *
 *   apply_cost many N REPEATS     k = 1 against k = 3 fields, wall time of the apply alone
 *   apply_cost order N REPEATS    order 1 against order 2, wall time of init + one apply
 *   apply_cost count K N          for callgrind: init (order 1), then 4 applies of K fields
 *   apply_cost init ORDER N       for callgrind: one init of that order and one apply
 *
 * FPM on N uniform random points in the unit square, h = 1.2 dx, the cubic spline; threads as
 * OpenMP's default (set OMP_NUM_THREADS). The variants of a comparison run in turn within each
 * repeat, alternating which goes first; a time is the median over the repeats and a ratio the
 * median of the ratios within each repeat, so that a slow spell of a shared machine touches both
 * sides of a ratio. IFPM_SIMD=baseline selects apply's baseline x86-64 pass, IFPM_SIMD=avx2 its
 * AVX2 one (README). */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <ifpm/ifpm.h>

#include "bench_timing.h"

enum { MAX_REPEATS = 51, APPLIES = 4, FIELDS = 3 };

static void check(int status, const char *what) {
  if (status != IFPM_SUCCESS) {
    fprintf(stderr, "apply_cost: %s: %s\n", what, ifpm_last_error());
    exit(1);
  }
}

typedef struct {
  size_t n;
  double *x, *f; /* positions (n x 2), FIELDS fields f[i*FIELDS + c] */
  double *value, *grad;
  ifpm_particles *particles;
  ifpm_kernel *kernel;
} Cloud;

static Cloud make_cloud(size_t n) {
  Cloud c = {n,
             malloc(2 * n * sizeof(double)),
             malloc(FIELDS * n * sizeof(double)),
             malloc(FIELDS * n * sizeof(double)),
             malloc(2 * FIELDS * n * sizeof(double)),
             NULL,
             NULL};
  if (!c.x || !c.f || !c.value || !c.grad) check(IFPM_ENOMEM, "malloc");
  uint64_t state = 12345;
  for (size_t e = 0; e < 2 * n; ++e) c.x[e] = bench_uniform(&state);
  for (size_t i = 0; i < n; ++i)
    for (size_t k = 0; k < FIELDS; ++k)
      c.f[i * FIELDS + k] = sin(3.0 * c.x[2 * i] + (double)k) + c.x[2 * i + 1];
  const double dx = 1.0 / sqrt((double)n);
  c.particles = ifpm_particles_alloc(2, n);
  if (!c.particles) check(IFPM_ENOMEM, "ifpm_particles_alloc");
  check(ifpm_particles_set_positions(c.particles, c.x), "ifpm_particles_set_positions");
  check(ifpm_particles_volumes_uniform(c.particles, dx * dx), "ifpm_particles_volumes_uniform");
  c.kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 * dx);
  if (!c.kernel) check(IFPM_EINVAL, "ifpm_kernel_alloc");
  return c;
}

static ifpm_approx *make_fpm(const Cloud *c, int order) {
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 2, c->kernel);
  if (!a) check(IFPM_ENOMEM, "ifpm_approx_alloc");
  check(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, order), "order");
  return a;
}

/* One field (first_field, the first of f) by ifpm_approx_apply, or `fields` by
   ifpm_approx_apply_many. */
static void apply_fields(const ifpm_approx *a, const Cloud *c, size_t fields, const double *first_field) {
  if (fields == 1) {
    check(ifpm_approx_apply(a, first_field, c->value, c->grad), "ifpm_approx_apply");
  } else {
    check(ifpm_approx_apply_many(a, fields, c->f, c->value, c->grad), "ifpm_approx_apply_many");
  }
}

int main(int argc, char **argv) {
  if (argc != 4) {
    fprintf(stderr,
            "usage: apply_cost many|order N REPEATS, or apply_cost count K N, or apply_cost init ORDER N\n");
    return 2;
  }
  const char *mode = argv[1];
  const bool counting = strcmp(mode, "count") == 0 || strcmp(mode, "init") == 0;
  const long parameter = counting ? strtol(argv[2], NULL, 10) : 0;
  const size_t n = (size_t)strtoul(argv[counting ? 3 : 2], NULL, 10);
  const size_t repeats = counting ? 1 : (size_t)strtoul(argv[3], NULL, 10);
  if (n < 100 || repeats < 1 || repeats > MAX_REPEATS) {
    fprintf(stderr, "apply_cost: N >= 100, 1 <= REPEATS <= %d\n", MAX_REPEATS);
    return 2;
  }
  Cloud c = make_cloud(n);
  /* The first field on its own, copied here and not in the timed applies. */
  double *first_field = malloc(n * sizeof(double));
  if (!first_field) check(IFPM_ENOMEM, "malloc");
  for (size_t i = 0; i < n; ++i) first_field[i] = c.f[i * FIELDS];
  if (strcmp(mode, "count") == 0) { /* callgrind --toggle-collect='ifpm_approx_apply*' */
    ifpm_approx *a = make_fpm(&c, 1);
    check(ifpm_approx_init(a, c.particles), "ifpm_approx_init");
    for (int r = 0; r < APPLIES; ++r)
      apply_fields(a, &c, parameter == 1 ? 1 : (size_t)parameter, first_field);
    printf("value[0] %.17g\n", c.value[0]);
    ifpm_approx_free(a);
  } else if (strcmp(mode, "init") == 0) { /* callgrind --toggle-collect=ifpm_approx_init */
    ifpm_approx *a = make_fpm(&c, (int)parameter);
    check(ifpm_approx_init(a, c.particles), "ifpm_approx_init");
    apply_fields(a, &c, 1, first_field);
    printf("value[0] %.17g grad[0] %.17g\n", c.value[0], c.grad[0]);
    ifpm_approx_free(a);
  } else if (strcmp(mode, "many") == 0) {
    ifpm_approx *a = make_fpm(&c, 1);
    check(ifpm_approx_init(a, c.particles), "ifpm_approx_init");
    double one[MAX_REPEATS], three[MAX_REPEATS], ratio[MAX_REPEATS];
    apply_fields(a, &c, FIELDS, first_field); /* warm: the gather buffer and the pages */
    for (size_t r = 0; r < repeats; ++r) {
      for (int turn = 0; turn < 2; ++turn) {
        const size_t fields = (turn + r) % 2 ? FIELDS : 1;
        const double start = bench_now();
        apply_fields(a, &c, fields, first_field);
        (fields == 1 ? one : three)[r] = bench_now() - start;
      }
      ratio[r] = three[r] / one[r];
    }
    printf("| k = 1 apply | k = 3 apply_many | ratio |\n|---|---|---|\n");
    printf("| %.2f ms | %.2f ms | %.2f |\n", 1e3 * bench_median(one, repeats),
           1e3 * bench_median(three, repeats), bench_median(ratio, repeats));
    ifpm_approx_free(a);
  } else if (strcmp(mode, "order") == 0) {
    double time[2][MAX_REPEATS], ratio[MAX_REPEATS];
    for (size_t r = 0; r < repeats; ++r) {
      for (int turn = 0; turn < 2; ++turn) {
        const int order = (turn + (int)r) % 2 ? 2 : 1;
        ifpm_approx *a = make_fpm(&c, order);
        const double start = bench_now();
        check(ifpm_approx_init(a, c.particles), "ifpm_approx_init");
        apply_fields(a, &c, 1, first_field);
        time[order - 1][r] = bench_now() - start;
        ifpm_approx_free(a);
      }
      ratio[r] = time[1][r] / time[0][r];
    }
    printf("| order 1 init + apply | order 2 init + apply | ratio |\n|---|---|---|\n");
    printf("| %.3f s | %.3f s | %.2f |\n", bench_median(time[0], repeats), bench_median(time[1], repeats),
           bench_median(ratio, repeats));
  } else {
    fprintf(stderr, "apply_cost: unknown mode %s\n", mode);
    return 2;
  }
  free(first_field);
  ifpm_particles_free(c.particles);
  ifpm_kernel_free(c.kernel);
  free(c.x), free(c.f), free(c.value), free(c.grad);
  return 0;
}
