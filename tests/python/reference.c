/* Reference results of the C library for tests/python/test_ifpm.py.
 *
 *   ifpm_reference INPUT OUTPUT
 *
 * INPUT (text): a line "dim n h", then n lines "x_0 .. x_{dim-1} volume f".
 * OUTPUT (text): for each method sph, fpm, ifpm (cubic spline kernel of smoothing length h), a
 * line with the method's name, then n lines "value grad_0 .. grad_{dim-1} cond flags".
 * Numbers are printed with 17 significant digits, so they read back exactly.
 */
#include <stdio.h>
#include <stdlib.h>

#include <ifpm/ifpm.h>

static int fail(const char *what) {
  fprintf(stderr, "ifpm_reference: %s: %s\n", what, ifpm_last_error());
  return 1;
}

static int write_method(FILE *out, const char *method, const ifpm_particles *particles,
                        const ifpm_kernel *kernel, const double *f) {
  const size_t dim = ifpm_particles_dim(particles), n = ifpm_particles_size(particles);
  ifpm_approx *approx = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, kernel);
  double *value = malloc(n * sizeof *value), *grad = malloc(n * dim * sizeof *grad);
  double *cond = malloc(n * sizeof *cond);
  unsigned *flags = malloc(n * sizeof *flags);
  int status = 1;
  if (approx == NULL) {
    status = fail(method);
  } else if (value == NULL || grad == NULL || cond == NULL || flags == NULL) {
    fprintf(stderr, "ifpm_reference: out of memory\n");
  } else if (ifpm_approx_init(approx, particles) != IFPM_SUCCESS ||
             ifpm_approx_apply(approx, f, value, grad) != IFPM_SUCCESS ||
             ifpm_approx_diagnostics(approx, cond, flags) != IFPM_SUCCESS) {
    status = fail(method);
  } else {
    fprintf(out, "%s\n", method);
    for (size_t i = 0; i < n; ++i) {
      fprintf(out, "%.17g", value[i]);
      for (size_t d = 0; d < dim; ++d) fprintf(out, " %.17g", grad[i * dim + d]);
      fprintf(out, " %.17g %u\n", cond[i], flags[i]);
    }
    status = 0;
  }
  free(value);
  free(grad);
  free(cond);
  free(flags);
  ifpm_approx_free(approx);
  return status;
}

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s INPUT OUTPUT\n", argv[0]);
    return 2;
  }
  FILE *in = fopen(argv[1], "r");
  if (in == NULL) {
    perror(argv[1]);
    return 1;
  }
  size_t dim = 0, n = 0;
  double h = 0;
  if (fscanf(in, "%zu %zu %lf", &dim, &n, &h) != 3 || dim < 1 || dim > 3 || n == 0) {
    fprintf(stderr, "ifpm_reference: %s: bad header, expected \"dim n h\"\n", argv[1]);
    fclose(in);
    return 1;
  }
  double *x = malloc(n * dim * sizeof *x), *volumes = malloc(n * sizeof *volumes);
  double *f = malloc(n * sizeof *f);
  int status = 0;
  if (x == NULL || volumes == NULL || f == NULL) {
    fprintf(stderr, "ifpm_reference: out of memory\n");
    status = 1;
  }
  for (size_t i = 0; i < n && status == 0; ++i) {
    for (size_t d = 0; d < dim && status == 0; ++d)
      if (fscanf(in, "%lf", &x[i * dim + d]) != 1) status = 1;
    if (status == 0 && fscanf(in, "%lf %lf", &volumes[i], &f[i]) != 2) status = 1;
    if (status) fprintf(stderr, "ifpm_reference: %s: particle %zu is incomplete\n", argv[1], i);
  }
  fclose(in);

  ifpm_particles *particles = status ? NULL : ifpm_particles_alloc(dim, n);
  ifpm_kernel *kernel = status ? NULL : ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
  if (status == 0) {
    if (particles == NULL || kernel == NULL || ifpm_particles_set_positions(particles, x) ||
        ifpm_particles_set_volumes(particles, volumes))
      status = fail(argv[1]);
  }
  FILE *out = status ? NULL : fopen(argv[2], "w");
  if (status == 0 && out == NULL) {
    perror(argv[2]);
    status = 1;
  }
  static const char *const methods[] = {"sph", "fpm", "ifpm"};
  for (size_t m = 0; m < sizeof methods / sizeof *methods && status == 0; ++m)
    status = write_method(out, methods[m], particles, kernel, f);
  if (out != NULL && fclose(out) != 0) {
    perror(argv[2]);
    status = 1;
  }
  ifpm_kernel_free(kernel);
  ifpm_particles_free(particles);
  free(x);
  free(volumes);
  free(f);
  return status;
}
