/* What IFPM's accuracy costs in time: a sweep of IFPM_PARAM_STENCIL_COND (the condition number
 * above which IFPM replaces its dim + 1 nearest particles by a least-squares stencil) on random
 * particles, against FPM on the same set. Prints a markdown table: share of repaired stencils,
 * gradient mean square error of f = sin 3x cos 2y cos z (over all particles and over those at
 * least 0.1 from the faces), and the median init time of R runs, with its ratio to FPM's init
 * measured in the same run.
 *
 * usage: stencil_cond [DIM [N [R]]]   (default 3 100000 5)  */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include <ifpm/ifpm.h>

static double seconds_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* SplitMix64: the same points on every platform. */
static double uniform01(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return (double)(z >> 11) * 0x1.0p-53;
}

static int compare_doubles(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static void fail(const char *what) {
  fprintf(stderr, "stencil_cond: %s: %s\n", what, ifpm_last_error());
  exit(1);
}

struct result {
  double gradient_mse, interior_mse, init_median, repaired_share;
};

/* Median init time over `repeats` fresh approximators, then the errors of one apply. */
static struct result measure(const ifpm_approx_type *type, double stencil_cond, const ifpm_kernel *kernel,
                             const ifpm_particles *particles, size_t dim, size_t n, const double *x,
                             const double *f, const double *exact_gradient, int repeats) {
  double times[64];
  struct result r = {0, 0, 0, 0};
  double *gradient = malloc(n * dim * sizeof *gradient);
  if (!gradient) fail("out of memory");
  for (int k = 0; k < repeats; ++k) {
    ifpm_approx *a = ifpm_approx_alloc(type, dim, kernel);
    if (!a) fail("ifpm_approx_alloc");
    if (stencil_cond > 0 && ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_COND, stencil_cond)) fail("set_param");
    if (ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1)) fail("set_param");
    const double start = seconds_now();
    if (ifpm_approx_init(a, particles)) fail("ifpm_approx_init");
    times[k] = seconds_now() - start;
    if (k + 1 == repeats) {
      if (ifpm_approx_apply(a, f, NULL, gradient)) fail("ifpm_approx_apply");
      size_t interior = 0;
      for (size_t i = 0; i < n; ++i) {
        double e2 = 0;
        int inside = 1;
        for (size_t d = 0; d < dim; ++d) {
          const double e = gradient[i * dim + d] - exact_gradient[i * dim + d];
          e2 += e * e;
          if (x[i * dim + d] < 0.1 || x[i * dim + d] > 0.9) inside = 0;
        }
        r.gradient_mse += e2 / (double)n;
        if (inside) r.interior_mse += e2, ++interior;
      }
      r.interior_mse /= (double)(interior ? interior : 1);
      r.repaired_share = (double)ifpm_approx_count_flagged(a) / (double)n;
    }
    ifpm_approx_free(a);
  }
  qsort(times, (size_t)repeats, sizeof times[0], compare_doubles);
  r.init_median = times[repeats / 2];
  free(gradient);
  return r;
}

int main(int argc, char **argv) {
  const size_t dim = argc > 1 ? (size_t)atoi(argv[1]) : 3;
  const size_t n = argc > 2 ? (size_t)atof(argv[2]) : 100000;
  int repeats = argc > 3 ? atoi(argv[3]) : 5;
  if (dim < 1 || dim > 3 || n < 10 || repeats < 1 || repeats > 64) {
    fprintf(stderr, "usage: stencil_cond [DIM (1-3) [N (>= 10) [REPEATS (1-64)]]]\n");
    return 2;
  }
  double *x = malloc(n * dim * sizeof *x), *f = malloc(n * sizeof *f), *exact = malloc(n * dim * sizeof *exact);
  if (!x || !f || !exact) fail("out of memory");
  uint64_t seed = 5;
  for (size_t e = 0; e < n * dim; ++e) x[e] = uniform01(&seed);
  for (size_t i = 0; i < n; ++i) {
    const double a = x[i * dim], b = dim > 1 ? x[i * dim + 1] : 0, c = dim > 2 ? x[i * dim + 2] : 0;
    f[i] = sin(3 * a) * cos(2 * b) * cos(c);
    exact[i * dim] = 3 * cos(3 * a) * cos(2 * b) * cos(c);
    if (dim > 1) exact[i * dim + 1] = -2 * sin(3 * a) * sin(2 * b) * cos(c);
    if (dim > 2) exact[i * dim + 2] = -sin(3 * a) * cos(2 * b) * sin(c);
  }
  const double spacing = pow(1.0 / (double)n, 1.0 / (double)dim);
  ifpm_particles *particles = ifpm_particles_alloc(dim, n);
  if (!particles || ifpm_particles_set_positions(particles, x) ||
      ifpm_particles_volumes_uniform(particles, pow(spacing, (double)dim)))
    fail("particles");
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 * spacing);
  if (!kernel) fail("ifpm_kernel_alloc");

  const struct result fpm = measure(ifpm_approx_fpm, 0, kernel, particles, dim, n, x, f, exact, repeats);
  printf("%zuD, %zu random particles, f = sin 3x cos 2y cos z, median init of %d runs, one thread\n\n", dim, n,
         repeats);
  printf("| method | STENCIL_COND | repaired | gradient MSE | interior gradient MSE | init | init / FPM's |\n");
  printf("|---|---|---|---|---|---|---|\n");
  printf("| FPM | - | - | %.2e | %.2e | %.3f s | 1 |\n", fpm.gradient_mse, fpm.interior_mse, fpm.init_median);
  const double conds[] = {1e300, 1000, 100, 30, 10, 3};
  const char *labels[] = {"inf (no repair)", "1000", "100 (default)", "30", "10", "3"};
  for (int c = 0; c < 6; ++c) {
    const struct result r = measure(ifpm_approx_ifpm, conds[c], kernel, particles, dim, n, x, f, exact, repeats);
    printf("| IFPM | %s | %.1f%% | %.2e | %.2e | %.3f s | %.2f |\n", labels[c], 100 * r.repaired_share, r.gradient_mse,
           r.interior_mse, r.init_median, r.init_median / fpm.init_median);
  }
  ifpm_kernel_free(kernel);
  ifpm_particles_free(particles);
  free(x), free(f), free(exact);
  return 0;
}
