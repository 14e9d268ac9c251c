/* scene_effects: seconds per step of a scene as effects are removed (doc/benchmarks.md).
 *
 *   scene_effects [METHOD [N [STEPS [REPEATS]]]]     defaults: fpm 33 200 11
 *
 * An N x N grid on the unit square, RK4, dt = 1e-4, u = sin(pi x) sin(pi y), with five effect
 * sets: diffusion + advection, diffusion, advection, reaction, reaction + source. Each repeat
 * runs every set once, in turn, on a fresh scene (set-up not timed): the per-step time of a
 * set is the median over the repeats, and its ratio to diffusion + advection the median of the
 * ratios within each repeat, so that a slow spell of a shared machine touches both sides of a
 * ratio. The operation counts per step (ifpm_scene_operation_counts) are exact; the times are
 * not, which is why they are measured here and not asserted by the tests. Prints a markdown
 * table. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_scene.h>

enum { SET_COUNT = 5, MAX_REPEATS = 101 };

static const char *const set_names[SET_COUNT] = {"diffusion + advection", "diffusion", "advection",
                                                 "reaction", "reaction + source"};
static const char *const set_effects[SET_COUNT] = {"diffusion = 0.1\nadvection = 1 0.5", "diffusion = 0.1",
                                                   "advection = 1 0.5", "reaction = 2",
                                                   "reaction = 2\nsource = x*y*t"};

static int compare_doubles(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *values, size_t count) {
  qsort(values, count, sizeof *values, compare_doubles);
  return count % 2 ? values[count / 2] : 0.5 * (values[count / 2 - 1] + values[count / 2]);
}

/* Seconds per step of one run, and its operation counts; a negative time on failure. */
static double run_once(const char *method, int n, size_t steps, int set, ifpm_scene_counts *counts) {
  char text[1024];
  snprintf(text, sizeof text,
           "[scene]\ndim = 2\nmethod = %s\n[particles]\nlayout = grid\nn = %d %d\nlo = 0 0\nhi = 1 1\n"
           "[field]\ninitial = sin(pi*x) * sin(pi*y)\n[effects]\n%s\n"
           "[time]\nt_end = %.17g\ndt = 1e-4\nintegrator = rk4\n",
           method, n, n, set_effects[set], 1e-4 * (double)steps);
  ifpm_scene *scene = ifpm_scene_load_string(text, "scene_effects.ini");
  int status = scene ? ifpm_scene_start(scene) : IFPM_EINVAL;
  for (size_t k = 0; status == IFPM_SUCCESS && k < steps; ++k) status = ifpm_scene_step(scene);
  if (status == IFPM_SUCCESS) status = ifpm_scene_operation_counts(scene, counts);
  const double seconds = status == IFPM_SUCCESS ? ifpm_scene_step_seconds(scene) / (double)steps : -1.0;
  if (status != IFPM_SUCCESS) fprintf(stderr, "scene_effects: %s: %s\n", set_names[set], ifpm_last_error());
  ifpm_scene_free(scene);
  return seconds;
}

int main(int argc, char **argv) {
  const char *method = argc > 1 ? argv[1] : "fpm";
  const int n = argc > 2 ? atoi(argv[2]) : 33;
  const long steps = argc > 3 ? atol(argv[3]) : 200;
  const long repeats = argc > 4 ? atol(argv[4]) : 11;
  if (argc > 5 || n < 3 || steps < 1 || repeats < 1 || repeats > MAX_REPEATS) {
    fprintf(stderr, "usage: scene_effects [METHOD [N >= 3 [STEPS >= 1 [REPEATS 1..%d]]]]\n", MAX_REPEATS);
    return 2;
  }
  static double seconds[SET_COUNT][MAX_REPEATS], ratios[SET_COUNT][MAX_REPEATS];
  ifpm_scene_counts counts[SET_COUNT];
  for (long r = 0; r < repeats; ++r) {
    for (int set = 0; set < SET_COUNT; ++set) {
      seconds[set][r] = run_once(method, n, (size_t)steps, set, &counts[set]);
      if (seconds[set][r] < 0) return 1;
    }
    for (int set = 0; set < SET_COUNT; ++set) ratios[set][r] = seconds[0][r] / seconds[set][r];
  }

  printf("%s, %d x %d grid, RK4, %ld steps per run, median of %ld runs per set\n\n", method, n, n, steps,
         repeats);
  printf(
      "| effects | ms per step | fastest..slowest run | diffusion + advection / this | gradients per step | "
      "Laplacians per step | approximator, stencil built |\n");
  printf("|---|---|---|---|---|---|---|\n");
  for (int set = 0; set < SET_COUNT; ++set) {
    const double per_step =
        median(seconds[set], (size_t)repeats); /* sorts: [0] fastest, [repeats-1] slowest */
    printf("| %s | %.4f | %.4f..%.4f | %.2f | %zu | %zu | %zu, %zu |\n", set_names[set], 1e3 * per_step,
           1e3 * seconds[set][0], 1e3 * seconds[set][repeats - 1], median(ratios[set], (size_t)repeats),
           counts[set].gradient_applications / (size_t)steps,
           counts[set].laplacian_applications / (size_t)steps, counts[set].approximator_builds,
           counts[set].laplacian_stencil_builds);
  }
  return 0;
}
