/* The paper's Table 1, SPH and IFPM columns: approximate f = 1 on ten scattered particles. */
#include <stdio.h>

#include <ifpm/ifpm.h>

int main(void) {
  const double x[10] = {0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800};
  const double f[10] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  double sph[10], ifpm[10];

  ifpm_particles *p = ifpm_particles_alloc(1, 10);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1.0);
  ifpm_approx *a_sph = ifpm_approx_alloc(ifpm_approx_sph, 1, k);
  ifpm_approx *a_ifpm = ifpm_approx_alloc(ifpm_approx_ifpm, 1, NULL);
  if (!p || !k || !a_sph || !a_ifpm || ifpm_particles_set_positions(p, x) ||
      ifpm_particles_volumes_voronoi1d(p, 0.0, 10.0) || ifpm_approx_init(a_sph, p) ||
      ifpm_approx_init(a_ifpm, p) || ifpm_approx_apply(a_sph, f, sph, NULL) ||
      ifpm_approx_apply(a_ifpm, f, ifpm, NULL)) {
    fprintf(stderr, "libifpm: %s\n", ifpm_last_error());
    return 1;
  }
  printf("     x      SPH     IFPM\n");
  for (int i = 0; i < 10; ++i) printf("%6.4f  %7.4f  %7.4f\n", x[i], sph[i], ifpm[i]);
  ifpm_approx_free(a_ifpm);
  ifpm_approx_free(a_sph);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  return 0;
}
