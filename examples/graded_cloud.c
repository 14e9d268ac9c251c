/* SPH, FPM and IFPM on a graded node set: the gradient error of f = sin 3x cos 2y on the nodes
 * of a .nodes file (the node count, then "x y" per node; tests/data/plate_with_hole.nodes is a
 * meshed plate with a hole, spacing 0.0016 to 0.041). Prints a markdown table: per method the
 * root mean square and the maximum over the nodes of |grad_approx - grad_exact| (Euclidean),
 * where the maximum is, and how many nodes carry a flag. SPH and FPM take one smoothing length
 * h = 1.2 times the mean nearest-neighbour spacing and the volume spacing^2 (a graded set has
 * no single right h: that is the point); IFPM needs neither.
 *
 * usage: graded_cloud NODES_FILE   (doc/stability.md, "Graded clouds") */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <ifpm/ifpm.h>

static void fail(const char *what) {
  fprintf(stderr, "graded_cloud: %s: %s\n", what, ifpm_last_error());
  exit(1);
}

/* Mean distance to the nearest other node, by brute force (a few thousand nodes). */
static double mean_spacing(const double *x, size_t n) {
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    double best = INFINITY;
    for (size_t j = 0; j < n; ++j)
      if (j != i) best = fmin(best, hypot(x[2 * j] - x[2 * i], x[2 * j + 1] - x[2 * i + 1]));
    sum += best;
  }
  return sum / (double)n;
}

static void report(const char *label, const ifpm_approx_type *type, const ifpm_kernel *kernel,
                   double stencil_cond, const ifpm_particles *particles, const double *x, size_t n,
                   const double *f, const double *exact) {
  double *grad = malloc(2 * n * sizeof *grad);
  if (!grad) fail("out of memory");
  ifpm_approx *a = ifpm_approx_alloc(type, 2, kernel);
  if (!a) fail("ifpm_approx_alloc");
  if (stencil_cond > 0 && ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_COND, stencil_cond)) fail("set_param");
  if (ifpm_approx_init(a, particles) || ifpm_approx_apply(a, f, NULL, grad)) fail(label);
  double sum = 0, max = 0;
  size_t where = 0;
  for (size_t i = 0; i < n; ++i) {
    const double e = hypot(grad[2 * i] - exact[2 * i], grad[2 * i + 1] - exact[2 * i + 1]);
    sum += e * e;
    if (e > max) max = e, where = i;
  }
  printf("| %s | %.3g | %.3g | (%.3g, %.3g) | %zu |\n", label, sqrt(sum / (double)n), max, x[2 * where],
         x[2 * where + 1], ifpm_approx_count_flagged(a));
  ifpm_approx_free(a);
  free(grad);
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: graded_cloud NODES_FILE\n");
    return 2;
  }
  FILE *in = fopen(argv[1], "r");
  size_t n = 0;
  if (!in || fscanf(in, "%zu", &n) != 1 || n < 3) {
    fprintf(stderr, "graded_cloud: %s: no node count\n", argv[1]);
    return 1;
  }
  double *x = malloc(2 * n * sizeof *x), *f = malloc(n * sizeof *f), *exact = malloc(2 * n * sizeof *exact);
  if (!x || !f || !exact) fail("out of memory");
  for (size_t i = 0; i < n; ++i)
    if (fscanf(in, "%lf %lf", &x[2 * i], &x[2 * i + 1]) != 2) {
      fprintf(stderr, "graded_cloud: %s: node %zu unreadable\n", argv[1], i);
      return 1;
    }
  fclose(in);
  for (size_t i = 0; i < n; ++i) {
    const double a = x[2 * i], b = x[2 * i + 1];
    f[i] = sin(3 * a) * cos(2 * b);
    exact[2 * i] = 3 * cos(3 * a) * cos(2 * b);
    exact[2 * i + 1] = -2 * sin(3 * a) * sin(2 * b);
  }
  const double spacing = mean_spacing(x, n);
  ifpm_particles *particles = ifpm_particles_alloc(2, n);
  if (!particles || ifpm_particles_set_positions(particles, x) ||
      ifpm_particles_volumes_uniform(particles, spacing * spacing))
    fail("particles");
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 * spacing);
  if (!kernel) fail("ifpm_kernel_alloc");
  printf("%zu nodes, mean nearest spacing %.4g, f = sin 3x cos 2y, gradient error |grad - exact|\n\n", n,
         spacing);
  printf("| method | rms | max | at | flagged |\n|---|---|---|---|---|\n");
  report("SPH, h = 1.2 spacings", ifpm_approx_sph, kernel, 0, particles, x, n, f, exact);
  report("FPM, h = 1.2 spacings", ifpm_approx_fpm, kernel, 0, particles, x, n, f, exact);
  report("IFPM (defaults)", ifpm_approx_ifpm, NULL, 0, particles, x, n, f, exact);
  report("IFPM, STENCIL_COND 10", ifpm_approx_ifpm, NULL, 10, particles, x, n, f, exact);
  report("IFPM, STENCIL_COND 3", ifpm_approx_ifpm, NULL, 3, particles, x, n, f, exact);
  ifpm_kernel_free(kernel);
  ifpm_particles_free(particles);
  free(x), free(f), free(exact);
  return 0;
}
