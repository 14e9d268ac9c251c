/* Prints the paper's Tables 1, 2 and 4 in its layout, and a 2D analogue of Table 3, computed
   with libifpm under the settings that reproduce them (doc/paper.md). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <ifpm/ifpm.h>

static const char *method_names[3] = {"sph", "fpm", "ifpm"};

static void die(const char *what) {
  fprintf(stderr, "paper_tables: %s: %s\n", what, ifpm_last_error());
  exit(1);
}

/* value (n) of each method for field f on particles p; kernel k (ifpm ignores it). */
static void approximate(const ifpm_particles *p, const ifpm_kernel *k, const double *f,
                        double *values[3]) {
  for (int m = 0; m < 3; ++m) {
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method_names[m]),
                                       ifpm_particles_dim(p), k);
    if (!a || ifpm_approx_init(a, p) || ifpm_approx_apply(a, f, values[m], NULL)) die(method_names[m]);
    ifpm_approx_free(a);
  }
}

static void tables_1_and_2(void) {
  const double x[10] = {0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800};
  ifpm_particles *p = ifpm_particles_alloc(1, 10);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1.0);
  if (!p || !k || ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_voronoi1d(p, 0, 10))
    die("tables 1-2 set-up");
  for (int table = 1; table <= 2; ++table) {
    double f[10], sph[10], fpm[10], ifpm[10], *values[3] = {sph, fpm, ifpm};
    for (int i = 0; i < 10; ++i) f[i] = table == 1 ? 1.0 : x[i];
    approximate(p, k, f, values);
    const double scale = table == 1 ? 1e-15 : 1e-14;
    printf("Table %d. Reproduced results for f(x) = %s (10 particles on [0, 10], h = 1)\n", table,
           table == 1 ? "1" : "x");
    printf("  Exact f |   SPH f^    Error |   FPM f^  Error/1e%d |  IFPM f^  Error/1e-15\n",
           table == 1 ? -15 : -14);
    for (int i = 0; i < 10; ++i)
      printf("  %7.4f | %8.4f %8.4f | %8.4f %10.4f | %8.4f %10.4f\n", f[i], sph[i], sph[i] - f[i],
             fpm[i], (fpm[i] - f[i]) / scale, ifpm[i], (ifpm[i] - f[i]) / 1e-15);
    printf("\n");
  }
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

static void table_4(void) {
  printf("Table 4. MSE on uniform particles over [0, 100], V = dx, h = 1.2 dx\n");
  printf("  %-6s %-9s %12s %12s %12s\n", "n", "f", "SPH", "FPM", "IFPM");
  const size_t counts[2] = {11, 10001};
  for (int c = 0; c < 2; ++c) {
    const size_t n = counts[c];
    const double dx = 100.0 / (double)(n - 1);
    double *x = malloc(n * sizeof *x), *f = malloc(n * sizeof *f), *values[3];
    for (int m = 0; m < 3; ++m) values[m] = malloc(n * sizeof(double));
    for (size_t i = 0; i < n; ++i) x[i] = 100.0 * (double)i / (double)(n - 1);
    ifpm_particles *p = ifpm_particles_alloc(1, n);
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1.2 * dx);
    if (!p || !k || ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_uniform(p, dx))
      die("table 4 set-up");
    const char *labels[3] = {"1", "x", "x^2"};
    for (int power = 0; power < 3; ++power) {
      for (size_t i = 0; i < n; ++i) f[i] = pow(x[i], power);
      approximate(p, k, f, values);
      printf("  %-6zu %-9s", n, labels[power]);
      for (int m = 0; m < 3; ++m) {
        double sum = 0;
        for (size_t i = 0; i < n; ++i) sum += (values[m][i] - f[i]) * (values[m][i] - f[i]);
        printf(" %12.4e", sum / (double)n);
      }
      printf("\n");
    }
    for (int m = 0; m < 3; ++m) free(values[m]);
    free(x);
    free(f);
    ifpm_kernel_free(k);
    ifpm_particles_free(p);
  }
  printf("  Paper: SPH 0.0089 54.6845 6.3848e5 | 1.3038e-5 0.0598 554.8744; FPM x^2 1.8257e3 |"
         " 2.2677e-9; IFPM x^2 1.5455e4 | 1.0068e-8.\n"
         "  IFPM x^2 at n = 10001 is exactly (9999 + 2*4) dx^4 / 10001 = 1.0006e-8 (interior error\n"
         "  dx^2, the two end particles -2 dx^2); the paper's 1.0068e-8 does not follow from its\n"
         "  settings. FPM and IFPM store weights for f_j - f_i, so constants come out exact (0).\n\n");
}

/* SplitMix64: the same random set on every platform. */
static double uniform(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (double)((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
}

static void table_3(void) {
  const size_t n = 5664;
  double *x = malloc(2 * n * sizeof *x), *f = malloc(n * sizeof *f), *values[3];
  for (int m = 0; m < 3; ++m) values[m] = malloc(n * sizeof(double));
  uint64_t seed = 3;
  for (size_t e = 0; e < 2 * n; ++e) x[e] = 100.0 * uniform(&seed);
  const double spacing = 100.0 / sqrt((double)n);
  ifpm_particles *p = ifpm_particles_alloc(2, n);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 * spacing);
  if (!p || !k || ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_uniform(p, 1e4 / (double)n))
    die("table 3 set-up");
  printf("Table 3 (2D analogue). MSE, %zu random particles in [0, 100]^2, h = 1.2 mean spacing, V = area/n\n", n);
  printf("  %-16s %12s %12s %12s\n", "f", "SPH", "FPM", "IFPM");
  for (int linear = 0; linear < 2; ++linear) {
    for (size_t i = 0; i < n; ++i) f[i] = linear ? x[2 * i] + x[2 * i + 1] : 1.0;
    approximate(p, k, f, values);
    printf("  %-16s", linear ? "f(x,y) = x + y" : "f(x,y) = 1");
    for (int m = 0; m < 3; ++m) {
      double sum = 0;
      for (size_t i = 0; i < n; ++i) sum += (values[m][i] - f[i]) * (values[m][i] - f[i]);
      printf(" %12.4e", sum / (double)n);
    }
    printf("\n");
  }
  printf("  Paper (its own random set): SPH 0.0357 427.7285; FPM 1.5834e-32 3.8521e-28; IFPM 7.4650e-31 2.1792e-27\n\n");
  for (int m = 0; m < 3; ++m) free(values[m]);
  free(x);
  free(f);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

int main(void) {
  printf("libifpm %s: the tables of \"An effective improved algorithm for Finite Particle Method\"\n\n",
         ifpm_version());
  tables_1_and_2();
  table_3();
  table_4();
  return 0;
}
