/* supports_cost: what supports that fit the cloud buy and cost (doc/benchmarks.md, doc/stability.md).
 *
 *   supports_cost [N [REPEATS [NODES_FILE]]]        defaults: 1000000 5, no node file
 *
 * 1. N uniform random points in the unit square, h = 1.2 dx, f = sin 3x + y, FPM on one thread:
 *    init + apply with IFPM_PARAM_SUPPORT_REPAIR on and off, and the worst gradient error of each.
 * 2. The same points with automatic supports (SUPPORT_NEIGHBOURS = 9, factor 1.5) against a
 *    fixed h giving the same mean neighbour count: init time of each.
 * 3. With NODES_FILE (a count, then one "x y" per line: e.g. tests/data/plate_with_hole.nodes),
 *    f = sin 3x cos 2y on those nodes: gradient rms and max error and init + apply time of SPH,
 *    FPM and IFPM with each option.
 * Each repeat runs the variants of a comparison in turn, alternating which goes first; a time is
 * the median over the repeats and a ratio the median of the ratios within each repeat, so a slow
 * spell of a shared machine touches both sides of a ratio. Prints markdown tables. */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <ifpm/ifpm.h>

#include "bench_timing.h"

enum { MAX_REPEATS = 51 };

static void die(const char *what) {
  fprintf(stderr, "supports_cost: %s: %s\n", what, ifpm_last_error());
  exit(1);
}

/* One method and its options on a cloud. */
typedef struct {
  const char *label, *method;
  double h;              /* the kernel's h (unused by ifpm) */
  double neighbours;     /* IFPM_PARAM_SUPPORT_NEIGHBOURS */
  double repair;         /* IFPM_PARAM_SUPPORT_REPAIR */
  int volumes;           /* 0: the given uniform volume, 1: from the number density, 2: nearest spacing squared */
  int own_lengths;       /* 1: h_i = 1.2 x the nearest spacing (node files only) */
} variant;

typedef struct {
  double seconds, rms, max, value_rms;
  size_t flagged, entries;
} result;

/* Each point's squared distance to its nearest other point (by brute force: the node files are
   small), the volumes of variants with `volumes = 2`; set by main for the node file. */
static double *nearest_squared;

/* Init + apply of one variant on the points (volumes v), f and its exact gradient. */
static result run(const variant *v, const double *x, size_t n, double volume, const double *f, const double *exact) {
  ifpm_particles *p = ifpm_particles_alloc(2, n);
  if (!p || ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_uniform(p, volume)) die("particles");
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, v->h);
  if (!k) die("kernel");
  if (v->own_lengths) {
    double *lengths = malloc(n * sizeof *lengths);
    for (size_t i = 0; i < n; ++i) lengths[i] = 1.2 * sqrt(nearest_squared[i]);
    if (ifpm_particles_set_smoothing_lengths(p, lengths)) die("smoothing lengths");
    free(lengths);
  }
  if (v->volumes == 1 && ifpm_particles_volumes_from_density(p, k)) die("density volumes");
  if (v->volumes == 2 && ifpm_particles_set_volumes(p, nearest_squared)) die("nearest spacing volumes");
  const int kernel_method = strcmp(v->method, "ifpm") != 0;
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(v->method), 2, kernel_method ? k : NULL);
  if (!a || ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1) ||
      ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, v->neighbours) ||
      ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, v->repair))
    die(v->label);
  double *value = malloc(n * sizeof *value), *grad = malloc(2 * n * sizeof *grad);
  const double start = bench_now();
  if (ifpm_approx_init(a, p) || ifpm_approx_apply(a, f, value, grad)) die(v->label);
  result r = {bench_now() - start, 0, 0, 0, ifpm_approx_count_flagged(a), ifpm_approx_stencil_entries(a)};
  for (size_t i = 0; i < n; ++i) {
    r.value_rms += (value[i] - f[i]) * (value[i] - f[i]);
    const double ex = grad[2 * i] - exact[2 * i], ey = grad[2 * i + 1] - exact[2 * i + 1];
    r.rms += ex * ex + ey * ey;
    r.max = fmax(r.max, sqrt(ex * ex + ey * ey));
  }
  r.rms = sqrt(r.rms / (double)n);
  r.value_rms = sqrt(r.value_rms / (double)n);
  free(value);
  free(grad);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  return r;
}

/* Runs the variants `repeats` times in alternating order; prints one row each, with the ratio
   of its time to the first variant's. */
static void compare(const variant *variants, size_t count, long repeats, const double *x, size_t n, double volume,
                    const double *f, const double *exact) {
  double seconds[16][MAX_REPEATS], ratios[16][MAX_REPEATS];
  result last[16];
  for (long r = 0; r < repeats; ++r)
    for (size_t c = 0; c < count; ++c) {
      const size_t v = r % 2 ? count - 1 - c : c;
      last[v] = run(&variants[v], x, n, volume, f, exact);
      seconds[v][r] = last[v].seconds;
    }
  for (size_t v = 0; v < count; ++v)
    for (long r = 0; r < repeats; ++r) ratios[v][r] = seconds[v][r] / seconds[0][r];
  printf("| variant | init + apply | time / first | value rms | gradient rms | gradient max | flagged | entries per particle |\n");
  printf("|---|---|---|---|---|---|---|---|\n");
  for (size_t v = 0; v < count; ++v)
    printf("| %s | %.3f s | %.2f | %.3g | %.3g | %.3g | %zu | %.1f |\n", variants[v].label,
           bench_median(seconds[v], (size_t)repeats), bench_median(ratios[v], (size_t)repeats), last[v].value_rms, last[v].rms,
           last[v].max, last[v].flagged, (double)last[v].entries / (double)n);
  printf("\n");
}

static void field(const double *x, size_t n, int graded, double *f, double *exact) {
  for (size_t i = 0; i < n; ++i) {
    const double px = x[2 * i], py = x[2 * i + 1];
    if (graded) {
      f[i] = sin(3 * px) * cos(2 * py);
      exact[2 * i] = 3 * cos(3 * px) * cos(2 * py);
      exact[2 * i + 1] = -2 * sin(3 * px) * sin(2 * py);
    } else {
      f[i] = sin(3 * px) + py;
      exact[2 * i] = 3 * cos(3 * px);
      exact[2 * i + 1] = 1;
    }
  }
}

/* Each node's squared distance to its nearest other node, by brute force: the node files are small. */
static double *nearest_distances_squared(const double *x, size_t n) {
  double *nearest = malloc(n * sizeof *nearest);
  for (size_t i = 0; i < n; ++i) {
    nearest[i] = INFINITY;
    for (size_t j = 0; j < n; ++j)
      if (j != i) {
        const double dx = x[2 * j] - x[2 * i], dy = x[2 * j + 1] - x[2 * i + 1];
        nearest[i] = fmin(nearest[i], dx * dx + dy * dy);
      }
  }
  return nearest;
}

int main(int argc, char **argv) {
  const size_t n = argc > 1 ? (size_t)atol(argv[1]) : 1000000;
  const long repeats = argc > 2 ? atol(argv[2]) : 5;
  if (n < 100 || repeats < 1 || repeats > MAX_REPEATS) {
    fprintf(stderr, "usage: supports_cost [N >= 100 [REPEATS 1..%d [NODES_FILE]]]\n", MAX_REPEATS);
    return 2;
  }
  double *x = malloc(2 * n * sizeof *x), *f = malloc(n * sizeof *f), *exact = malloc(2 * n * sizeof *exact);
  uint64_t seed = 2024;
  for (size_t e = 0; e < 2 * n; ++e) x[e] = bench_uniform(&seed);
  field(x, n, 0, f, exact);
  const double dx = 1.0 / sqrt((double)n);

  printf("## %zu random points, h = 1.2 dx, FPM, f = sin 3x + y (medians of %ld)\n\n", n, repeats);
  const variant repair[] = {{"support repair off", "fpm", 1.2 * dx, 0, 0, 0, 0},
                            {"support repair on (default)", "fpm", 1.2 * dx, 0, 1, 0, 0}};
  compare(repair, 2, repeats, x, n, dx * dx, f, exact);

  /* the fixed h whose support holds the automatic supports' mean count of points, the particle
     itself (left out of FPM's stored entries) included: pi (2h)^2 n = entries / n + 1 */
  const variant automatic = {"automatic supports, k = 9", "fpm", dx, 9, 1, 0, 0};
  const result probe = run(&automatic, x, n, dx * dx, f, exact);
  const double same_count_h = 0.5 * sqrt(((double)probe.entries / (double)n + 1) / (acos(-1.0) * (double)n));
  printf("## Automatic supports against a fixed h with the same mean neighbour count (h = %.3f dx)\n\n",
         same_count_h / dx);
  const variant supports[] = {{"fixed h", "fpm", same_count_h, 0, 1, 0, 0}, automatic};
  compare(supports, 2, repeats, x, n, dx * dx, f, exact);

  if (argc > 3) {
    FILE *file = fopen(argv[3], "r");
    size_t nodes = 0;
    if (!file || fscanf(file, "%zu", &nodes) != 1 || nodes < 10) {
      fprintf(stderr, "supports_cost: cannot read %s\n", argv[3]);
      return 1;
    }
    double *y = malloc(2 * nodes * sizeof *y), *g = malloc(nodes * sizeof *g), *exact_g = malloc(2 * nodes * sizeof *exact_g);
    for (size_t e = 0; e < 2 * nodes; ++e)
      if (fscanf(file, "%lf", &y[e]) != 1) {
        fprintf(stderr, "supports_cost: %s: short file\n", argv[3]);
        return 1;
      }
    fclose(file);
    field(y, nodes, 1, g, exact_g);
    nearest_squared = nearest_distances_squared(y, nodes);
    double spacing = 0;
    for (size_t i = 0; i < nodes; ++i) spacing += sqrt(nearest_squared[i]) / (double)nodes;
    const double h = 1.2 * spacing;
    printf("## %zu graded nodes (%s), f = sin 3x cos 2y, h = 1.2 x mean spacing %.4g (medians of %ld)\n\n", nodes,
           argv[3], spacing, repeats);
    const variant graded[] = {{"ifpm (no kernel)", "ifpm", h, 0, 1, 0, 0},
                              {"sph, volumes mean spacing^2", "sph", h, 0, 1, 0, 0},
                              {"sph, volumes nearest spacing^2", "sph", h, 0, 1, 2, 0},
                              {"sph, density volumes", "sph", h, 0, 1, 1, 0},
                              {"sph, h_i = 1.2 nearest, volumes nearest^2", "sph", h, 0, 1, 2, 1},
                              {"sph, h_i = 1.2 nearest, density volumes", "sph", h, 0, 1, 1, 1},
                              {"fpm, h_i = 1.2 nearest", "fpm", h, 0, 1, 0, 1},
                              {"fpm, fixed h, repair off", "fpm", h, 0, 0, 0, 0},
                              {"fpm, fixed h, repair on", "fpm", h, 0, 1, 0, 0},
                              {"fpm, k = 9", "fpm", h, 9, 1, 0, 0},
                              {"fpm, k = 7", "fpm", h, 7, 1, 0, 0}};
    compare(graded, sizeof graded / sizeof graded[0], repeats, y, nodes, spacing * spacing, g, exact_g);
    free(y), free(g), free(exact_g), free(nearest_squared);
  }
  free(x), free(f), free(exact);
  return 0;
}
