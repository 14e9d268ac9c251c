/* init_repeat METHOD N REPEATS [DIM [STENCIL_SEARCH [PERIODIC]]]: REPEATS inits of one
   approximator on N random points in the unit square (cube), periodic on every axis if PERIODIC
   is 1, h = 1.2 spacings, one thread; prints each init's wall time in seconds. Run under `valgrind --tool=callgrind` for an instruction count that
   does not depend on the machine's load (doc/benchmarks.md, doc/stability.md). */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <ifpm/ifpm.h>

#include "bench_timing.h"

int main(int argc, char **argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: %s METHOD N REPEATS [DIM [STENCIL_SEARCH [PERIODIC]]]\n", argv[0]);
    return 2;
  }
  const char *method = argv[1];
  const size_t n = (size_t)atof(argv[2]), dim = argc > 4 ? (size_t)atoi(argv[4]) : 2;
  const int repeats = atoi(argv[3]);
  double *x = malloc(n * dim * sizeof *x);
  uint64_t seed = 3;
  for (size_t e = 0; e < n * dim; ++e) x[e] = bench_uniform(&seed);
  const double spacing = pow(1.0 / (double)n, 1.0 / (double)dim);
  ifpm_particles *p = ifpm_particles_alloc(dim, n);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 * spacing);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, k);
  if (!p || !k || !a || ifpm_particles_set_positions(p, x) ||
      ifpm_particles_volumes_uniform(p, pow(spacing, (double)dim)) || ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1) ||
      (argc > 5 && ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_SEARCH, atof(argv[5])))) {
    fprintf(stderr, "%s\n", ifpm_last_error());
    return 1;
  }
  const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  if (argc > 6 && atoi(argv[6]) == 1 && ifpm_particles_set_periodic(p, (1u << dim) - 1, lo, hi)) {
    fprintf(stderr, "%s\n", ifpm_last_error());
    return 1;
  }
  for (int r = 0; r < repeats; ++r) {
    const double start = bench_now();
    if (ifpm_approx_init(a, p)) {
      fprintf(stderr, "%s\n", ifpm_last_error());
      return 1;
    }
    printf("%.4f\n", bench_now() - start);
  }
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
  return 0;
}
