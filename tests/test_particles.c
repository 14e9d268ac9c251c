/* Particle sets: allocation, copies, volumes (uniform, given, 1D Voronoi). */
#include "ifpm_test.h"

static void test_alloc_defaults(void **state) {
  (void)state;
  ifpm_particles *p = ifpm_particles_alloc(3, 5);
  assert_non_null(p);
  assert_int_equal(ifpm_particles_dim(p), 3);
  assert_int_equal(ifpm_particles_size(p), 5);
  for (int i = 0; i < 15; ++i) IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[i], 0.0, 0);
  for (int i = 0; i < 5; ++i) IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[i], 1.0, 0);
  ifpm_particles_free(p);
  ifpm_particles_free(NULL);
  assert_int_equal(ifpm_particles_dim(NULL), 0);
  assert_int_equal(ifpm_particles_size(NULL), 0);
  assert_null(ifpm_particles_positions(NULL));
  assert_null(ifpm_particles_volumes(NULL));
}

/* The set copies: changing the caller's array afterwards changes nothing. */
static void test_positions_are_copied(void **state) {
  (void)state;
  double x[6] = {1, 2, 3, 4, 5, 6};
  ifpm_particles *p = ifpm_particles_alloc(2, 3);
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, x));
  x[0] = 100;
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[0], 1.0, 0);
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[5], 6.0, 0);
  double v[3] = {0.5, 0.25, 2.0};
  IFPM_ASSERT_OK(ifpm_particles_set_volumes(p, v));
  v[1] = 7;
  IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[1], 0.25, 0);
  IFPM_ASSERT_OK(ifpm_particles_volumes_uniform(p, 3.0));
  IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[2], 3.0, 0);
  ifpm_particles_free(p);
}

/* doc/paper.md's volumes for Tables 1-2: V_1 = (x_1 + x_2)/2 - 0, V_k = (x_{k+1} - x_{k-1})/2,
   V_10 = 10 - (x_9 + x_10)/2; given in shuffled order they follow their particles. */
static void test_voronoi1d(void **state) {
  (void)state;
  const double x[10] = {0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800};
  const size_t order[10] = {3, 9, 0, 5, 1, 8, 2, 7, 4, 6};
  double shuffled[10];
  for (int i = 0; i < 10; ++i) shuffled[i] = x[order[i]];
  ifpm_particles *p = test_particles(1, 10, shuffled, 0);
  IFPM_ASSERT_OK(ifpm_particles_volumes_voronoi1d(p, 0.0, 10.0));
  const double *v = ifpm_particles_volumes(p);
  double total = 0;
  for (int i = 0; i < 10; ++i) {
    const size_t k = order[i];
    const double expected = k == 0 ? (x[0] + x[1]) / 2
                            : k == 9 ? 10.0 - (x[8] + x[9]) / 2
                                     : (x[k + 1] - x[k - 1]) / 2;
    IFPM_ASSERT_NEAR(v[i], expected, 1e-15);
    total += v[i];
  }
  IFPM_ASSERT_NEAR(total, 10.0, 1e-14);
  ifpm_particles_free(p);

  ifpm_particles *single = test_particles(1, 1, (double[]){0.4}, 0);
  IFPM_ASSERT_OK(ifpm_particles_volumes_voronoi1d(single, 0.0, 2.0));
  IFPM_ASSERT_NEAR(ifpm_particles_volumes(single)[0], 2.0, 0);
  ifpm_particles_free(single);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_alloc_defaults),
      cmocka_unit_test(test_positions_are_copied),
      cmocka_unit_test(test_voronoi1d),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
