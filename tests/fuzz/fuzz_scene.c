/* libFuzzer harness for scenes: the input bytes are a scene file's text, loaded, started and
   stepped a few times with the output files switched off. It aborts when the engine breaks a
   promise: a refused scene without a message naming "fuzz.ini", or a non-finite field or
   du/dt after a successful call (a flow: a non-finite velocity, or a density not positive). Scenes of more than a few hundred particles (or from a file)
   are skipped to keep every run short; ASan/UBSan catch the rest. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_scene.h>

enum { MAX_PARTICLES = 300, MAX_STEPS = 3 };

/* The particle count the scene asks for, or SIZE_MAX when too large or not countable here. */
static size_t requested_particles(const ifpm_scene *scene) {
  const char *layout = ifpm_scene_get(scene, "particles.layout");
  const char *counts = ifpm_scene_get(scene, "particles.n");
  if (!layout || strcmp(layout, "file") == 0 || !counts) return SIZE_MAX;
  double total = 1;
  const char *at = counts;
  for (;;) {
    char *end = NULL;
    const double value = strtod(at, &end);
    if (end == at) break;
    total *= value;
    at = end;
    while (*at == ' ' || *at == ',' || *at == '\t') ++at;
  }
  return total >= 1 && total <= MAX_PARTICLES ? (size_t)total : SIZE_MAX;
}

static void require_finite(const double *values, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (!isfinite(values[i])) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  char *text = malloc(size + 1);
  if (!text) return 0;
  memcpy(text, data, size);
  text[size] = '\0';
  ifpm_scene *scene = ifpm_scene_load_string(text, "fuzz.ini");
  free(text);
  if (!scene) {
    if (!strstr(ifpm_last_error(), "fuzz.ini")) abort();  /* every refusal names the file */
    return 0;
  }
  const char *keys[] = {"output.vtk", "output.csv"}, *values[] = {"", ""};
  if (requested_particles(scene) == SIZE_MAX || ifpm_scene_set_many(scene, 2, keys, values) != IFPM_SUCCESS ||
      ifpm_scene_start(scene) != IFPM_SUCCESS) {
    ifpm_scene_free(scene);
    return 0;
  }
  const size_t n = ifpm_scene_size(scene);
  if (ifpm_scene_get(scene, "flow.density")) { /* a flow: velocity and density, finite, rho > 0 */
    const size_t dim = ifpm_scene_dim(scene);
    double *v = malloc(n * dim * sizeof *v), *rho = malloc(n * sizeof *rho);
    for (int step = 0; v && rho && step < MAX_STEPS && ifpm_scene_steps_taken(scene) < ifpm_scene_total_steps(scene);
         ++step) {
      if (ifpm_scene_step(scene) != IFPM_SUCCESS) break;
      if (ifpm_scene_get_velocity(scene, v) != IFPM_SUCCESS || ifpm_scene_get_density(scene, rho) != IFPM_SUCCESS)
        abort();
      require_finite(v, n * dim);
      for (size_t i = 0; i < n; ++i)
        if (!(rho[i] > 0 && isfinite(rho[i]))) abort();
    }
    free(v), free(rho);
    ifpm_scene_free(scene);
    return 0;
  }
  double *u = malloc(n * sizeof *u), *dudt = malloc(n * sizeof *dudt);
  if (u && dudt && ifpm_scene_rhs(scene, dudt) == IFPM_SUCCESS) require_finite(dudt, n);
  for (int step = 0; u && step < MAX_STEPS && ifpm_scene_steps_taken(scene) < ifpm_scene_total_steps(scene); ++step) {
    if (ifpm_scene_step(scene) != IFPM_SUCCESS) break;
    if (ifpm_scene_get_field(scene, u) != IFPM_SUCCESS) abort();
    require_finite(u, n);
  }
  free(u), free(dudt);
  ifpm_scene_free(scene);
  return 0;
}
