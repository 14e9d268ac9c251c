// C API of scenes: argument checks and state, then the parser, the engine and the writers.
// Every SceneError becomes its status code with its message; guarded() (scene_guard.hpp) catches
// the rest.
#include <cstdarg>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <ifpm/ifpm_scene.h>

#include "config.hpp"
#include "distribution.hpp"
#include "engine.hpp"
#include "flow_engine.hpp"
#include "ini_source.hpp"
#include "output.hpp"
#include "scene_error.hpp"
#include "scene_guard.hpp"

using ifpm::scene::SceneError;

struct ifpm_scene {
  ifpm::scene::IniText text;
  std::vector<ifpm::scene::Override> overrides;
  ifpm::scene::Config config;
  // Before the engine, which refers to it: destroyed after it.
  std::unique_ptr<ifpm::scene::Distribution> distribution = std::make_unique<ifpm::scene::Distribution>();
  std::unique_ptr<ifpm::scene::Simulation> engine;  // an Engine, or a FlowEngine for a flow
  std::unique_ptr<ifpm::scene::OutputWriter> output;
  bool stop_requested = false;  // by ifpm_scene_stop(), during ifpm_scene_run()
};

namespace ifpm::scene {

int raise(int code, const char *file, int line, const char *fmt, ...) {
  char message[4096];  // ifpm_error() cuts what ifpm_last_error() cannot hold
  va_list arguments;
  va_start(arguments, fmt);
  std::vsnprintf(message, sizeof message, fmt, arguments);
  va_end(arguments);
  return ifpm_error(message, file, line, code);
}

}  // namespace ifpm::scene

namespace {

using ifpm::scene::guarded;

// A handle for a freshly read scene, once it passes every check.
ifpm_scene *make_scene(ifpm::scene::IniText text) {
  auto scene = std::make_unique<ifpm_scene>();
  scene->text = std::move(text);
  scene->config = ifpm::scene::build_config(scene->text, scene->overrides);
  return scene.release();
}

// The started scene's field engine, or nullptr for a flow.
ifpm::scene::Engine *field_engine(const ifpm_scene *s) {
  return dynamic_cast<ifpm::scene::Engine *>(s->engine.get());
}
ifpm::scene::FlowEngine *flow_engine(const ifpm_scene *s) {
  return dynamic_cast<ifpm::scene::FlowEngine *>(s->engine.get());
}

void ensure_started(ifpm_scene &s) {
  if (s.engine) return;
  // A flow runs whole on every process of a distribution (its particles move: each holds
  // them all and computes every row); the results are those of one process, and rank 0 writes.
  std::unique_ptr<ifpm::scene::Simulation> engine;
  if (s.config.flow)
    engine = std::make_unique<ifpm::scene::FlowEngine>(s.config);
  else
    engine = std::make_unique<ifpm::scene::Engine>(s.config, *s.distribution);
  s.output = std::make_unique<ifpm::scene::OutputWriter>(
      s.config.vtk, s.config.csv,
      s.config.vtk_binary ? ifpm::scene::VtkEncoding::binary : ifpm::scene::VtkEncoding::ascii);
  s.engine = std::move(engine);
}

// Rank 0 writes; every process gets its verdict, so that a file rank 0 cannot write stops all.
void write_output(ifpm_scene &s) {
  int status = IFPM_SUCCESS;
  std::string message;
  if (s.distribution->rank() == 0) {
    try {
      s.output->write(*s.engine);
    } catch (const SceneError &error) {
      status = error.code(), message = error.what();
    }
  }
  s.distribution->agree(status, message);
}

bool valid_effect(int effect) {
  return effect >= 0 && effect < static_cast<int>(IFPM_SCENE_EFFECT_COUNT);
}

// Applies the overrides to a copy, checks the whole scene, and commits only if it passes.
int set_many(const char *fn, ifpm_scene *s, std::size_t count, const char *const *keys,
             const char *const *values) {
  SCENE_REQUIRE_NONNULL(fn, s);
  if (s->engine) return SCENE_RAISE(IFPM_ESTATE, "%s: the scene has already started", fn);
  std::vector<ifpm::scene::Override> overrides = s->overrides;
  for (std::size_t k = 0; k < count; ++k) {
    if (keys[k] == nullptr) return SCENE_RAISE(IFPM_EINVAL, "%s: keys[%zu] is NULL", fn, k);
    if (values[k] == nullptr) return SCENE_RAISE(IFPM_EINVAL, "%s: values[%zu] is NULL", fn, k);
    if (!ifpm::scene::is_known_key(keys[k]))
      return SCENE_RAISE(IFPM_EINVAL,
                        "%s: unknown key '%.100s' (expected section.key, e.g. effects.diffusion)", fn,
                        keys[k]);
    bool replaced = false;
    for (ifpm::scene::Override &change : overrides)
      if (change.key == keys[k]) change.value = values[k], replaced = true;
    if (!replaced) overrides.push_back({keys[k], values[k]});
  }
  ifpm::scene::Config config = ifpm::scene::build_config(s->text, overrides);
  s->config = std::move(config);
  s->overrides = std::move(overrides);
  return IFPM_SUCCESS;
}

#define REQUIRE_STARTED(function, s)                                                                \
  do {                                                                                              \
    if (!(s)->engine)                                                                               \
      return SCENE_RAISE(IFPM_ESTATE, "%s: the scene has not started (ifpm_scene_start)", function); \
  } while (0)

// A flow's per-particle values into out.
template <typename Values>
int copy_flow(const char *fn, const ifpm_scene *s, double *out, Values values) {
  SCENE_REQUIRE_NONNULL(fn, s);
  SCENE_REQUIRE_NONNULL(fn, out);
  REQUIRE_STARTED(fn, s);
  const ifpm::scene::FlowEngine *flow = flow_engine(s);
  if (!flow)
    return SCENE_RAISE(IFPM_EINVAL, "%s: %s is not a flow (it has no [flow] section)", fn, s->config.name.c_str());
  const std::vector<double> copy = values(*flow);
  std::copy(copy.begin(), copy.end(), out);
  return IFPM_SUCCESS;
}

}  // namespace

extern "C" {

IFPM_API ifpm_scene *ifpm_scene_load_file(const char *path) {
  static const char *fn = "ifpm_scene_load_file";
  ifpm_scene *scene = nullptr;
  guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, path);
    scene = make_scene(ifpm::scene::read_ini_file(path));
    return IFPM_SUCCESS;
  });
  return scene;
}

IFPM_API ifpm_scene *ifpm_scene_load_string(const char *text, const char *name) {
  static const char *fn = "ifpm_scene_load_string";
  ifpm_scene *scene = nullptr;
  guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, text);
    scene = make_scene(ifpm::scene::read_ini_string(text, name ? name : "<string>"));
    return IFPM_SUCCESS;
  });
  return scene;
}

IFPM_API void ifpm_scene_free(ifpm_scene *s) {
  delete s;
}

IFPM_API int ifpm_scene_set(ifpm_scene *s, const char *key, const char *value) {
  static const char *fn = "ifpm_scene_set";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, key);
    SCENE_REQUIRE_NONNULL(fn, value);
    return set_many(fn, s, 1, &key, &value);
  });
}

IFPM_API int ifpm_scene_set_many(ifpm_scene *s, size_t count, const char *const *keys,
                                 const char *const *values) {
  static const char *fn = "ifpm_scene_set_many";
  return guarded(fn, [&]() -> int {
    if (count > 0) {
      SCENE_REQUIRE_NONNULL(fn, keys);
      SCENE_REQUIRE_NONNULL(fn, values);
    }
    return set_many(fn, s, count, keys, values);
  });
}

IFPM_API const char *ifpm_scene_get(const ifpm_scene *s, const char *key) {
  if (s == nullptr || key == nullptr) return nullptr;
  return ifpm::scene::guarded_alloc<const char>("ifpm_scene_get", [&]() -> const char * {
    const auto found = s->config.values.find(key);  // builds a std::string: may throw bad_alloc
    return found == s->config.values.end() ? nullptr : found->second.c_str();
  });
}

IFPM_API int ifpm_scene_start(ifpm_scene *s) {
  static const char *fn = "ifpm_scene_start";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    ensure_started(*s);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_step(ifpm_scene *s) {
  static const char *fn = "ifpm_scene_step";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    ensure_started(*s);
    s->engine->step();
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_write_output(ifpm_scene *s) {
  static const char *fn = "ifpm_scene_write_output";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    REQUIRE_STARTED(fn, s);
    write_output(*s);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_run(ifpm_scene *s, ifpm_scene_progress_t *progress, void *user) {
  static const char *fn = "ifpm_scene_run";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    ensure_started(*s);
    ifpm::scene::Simulation &engine = *s->engine;
    const std::size_t every = s->config.every;
    s->stop_requested = false;
    if (engine.steps_taken() == 0) write_output(*s);
    while (engine.steps_taken() < engine.total_steps()) {
      engine.step();
      const std::size_t step = engine.steps_taken();
      const bool written = step % every == 0 || step == engine.total_steps();
      if (written) write_output(*s);
      if (progress) progress(step, engine.total_steps(), engine.time(), user);
      // A request on any process stops all at this step (one agreement per step when distributed).
      if (s->distribution->any(s->stop_requested)) {  // the state it stops at is on file
        s->stop_requested = false;
        if (!written) write_output(*s);
        break;
      }
    }
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_stop(ifpm_scene *s) {
  static const char *fn = "ifpm_scene_stop";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    s->stop_requested = true;
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_started(const ifpm_scene *s) {
  return s && s->engine ? 1 : 0;
}

IFPM_API size_t ifpm_scene_dim(const ifpm_scene *s) {
  return s ? s->config.dim : 0;
}

IFPM_API size_t ifpm_scene_size(const ifpm_scene *s) {
  return s && s->engine ? s->engine->size() : 0;
}

IFPM_API double ifpm_scene_time(const ifpm_scene *s) {
  return s && s->engine ? s->engine->time() : 0.0;
}

IFPM_API double ifpm_scene_dt(const ifpm_scene *s) {
  return s && s->engine ? s->engine->dt() : 0.0;
}

IFPM_API size_t ifpm_scene_steps_taken(const ifpm_scene *s) {
  return s && s->engine ? s->engine->steps_taken() : 0;
}

IFPM_API size_t ifpm_scene_total_steps(const ifpm_scene *s) {
  return s && s->engine ? s->engine->total_steps() : 0;
}

IFPM_API int ifpm_scene_get_field(const ifpm_scene *s, double *u) {
  static const char *fn = "ifpm_scene_get_field";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, u);
    REQUIRE_STARTED(fn, s);
    const ifpm::scene::Engine *engine = field_engine(s);
    if (!engine)
      return SCENE_RAISE(IFPM_EINVAL,
                         "%s: %s is a flow, which has no scalar field (ifpm_scene_get_velocity, _pressure, _density)",
                         fn, s->config.name.c_str());
    std::copy(engine->field().begin(), engine->field().end(), u);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_get_positions(const ifpm_scene *s, double *x) {
  static const char *fn = "ifpm_scene_get_positions";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, x);
    REQUIRE_STARTED(fn, s);
    const std::vector<double> &positions = s->engine->positions();
    std::copy(positions.begin(), positions.end(), x);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_get_regions(const ifpm_scene *s, unsigned *region) {
  static const char *fn = "ifpm_scene_get_regions";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, region);
    REQUIRE_STARTED(fn, s);
    const std::vector<unsigned> &regions = s->engine->regions();
    std::copy(regions.begin(), regions.end(), region);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_rhs(ifpm_scene *s, double *dudt) {
  static const char *fn = "ifpm_scene_rhs";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, dudt);
    REQUIRE_STARTED(fn, s);
    ifpm::scene::Engine *engine = field_engine(s);
    if (!engine)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s is a flow: its right-hand side is not a scalar field", fn,
                         s->config.name.c_str());
    std::vector<double> result(engine->size());
    engine->current_rhs(result.data());
    std::copy(result.begin(), result.end(), dudt);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_has_effect(const ifpm_scene *s, int effect) {
  if (s == nullptr || !valid_effect(effect)) return 0;
  switch (effect) {
    case IFPM_SCENE_DIFFUSION: return s->config.diffusion ? 1 : 0;
    case IFPM_SCENE_ADVECTION: return s->config.advection ? 1 : 0;
    case IFPM_SCENE_REACTION: return s->config.reaction ? 1 : 0;
    case IFPM_SCENE_SOURCE: return s->config.source ? 1 : 0;
    case IFPM_SCENE_BOUNDARY: return s->config.boundary != ifpm::scene::BoundaryKind::none ? 1 : 0;
    default: break;
  }
  if (!s->config.flow) return 0;
  const ifpm::scene::FlowConfig &flow = *s->config.flow;
  switch (effect) {
    case IFPM_SCENE_PRESSURE: return flow.pressure_force ? 1 : 0;
    case IFPM_SCENE_VISCOSITY: return flow.viscosity ? 1 : 0;
    case IFPM_SCENE_BODY_FORCE: return flow.body_force ? 1 : 0;
    case IFPM_SCENE_DENSITY_DIFFUSION: return flow.density_diffusion ? 1 : 0;
    case IFPM_SCENE_SHIFTING: return flow.shifting ? 1 : 0;
  }
  return 0;
}

IFPM_API const char *ifpm_scene_effect_name(int effect) {
  if (!valid_effect(effect)) return nullptr;
  switch (static_cast<ifpm_scene_effect>(effect)) {
    case IFPM_SCENE_DIFFUSION: return "diffusion";
    case IFPM_SCENE_ADVECTION: return "advection";
    case IFPM_SCENE_REACTION: return "reaction";
    case IFPM_SCENE_SOURCE: return "source";
    case IFPM_SCENE_BOUNDARY: return "boundary";
    case IFPM_SCENE_PRESSURE: return "pressure";
    case IFPM_SCENE_VISCOSITY: return "viscosity";
    case IFPM_SCENE_BODY_FORCE: return "body_force";
    case IFPM_SCENE_DENSITY_DIFFUSION: return "density_diffusion";
    case IFPM_SCENE_SHIFTING: return "shifting";
  }
  return nullptr;
}

IFPM_API int ifpm_scene_effect_stats(const ifpm_scene *s, int effect, size_t *gradient_applications,
                                     size_t *laplacian_applications, double *seconds) {
  static const char *fn = "ifpm_scene_effect_stats";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    if (!valid_effect(effect)) return SCENE_RAISE(IFPM_EINVAL, "%s: unknown effect %d", fn, effect);
    ifpm::scene::EffectStats stats;
    if (s->engine) stats = s->engine->stats(static_cast<ifpm_scene_effect>(effect));
    if (gradient_applications) *gradient_applications = stats.counts.gradient_applications;
    if (laplacian_applications) *laplacian_applications = stats.counts.laplacian_applications;
    if (seconds) *seconds = stats.seconds;
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_operation_counts(const ifpm_scene *s, ifpm_scene_counts *counts) {
  static const char *fn = "ifpm_scene_operation_counts";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, counts);
    *counts = s->engine ? s->engine->operation_counts() : ifpm_scene_counts{};
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_effect_evaluations(const ifpm_scene *s, int effect, size_t *evaluations) {
  static const char *fn = "ifpm_scene_effect_evaluations";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, evaluations);
    if (!valid_effect(effect)) return SCENE_RAISE(IFPM_EINVAL, "%s: unknown effect %d", fn, effect);
    *evaluations = s->engine ? s->engine->stats(static_cast<ifpm_scene_effect>(effect)).evaluations : 0;
    return IFPM_SUCCESS;
  });
}

IFPM_API const char *ifpm_scene_laplacian(const ifpm_scene *s) {
  if (!s) return nullptr;
  const bool laplacian = s->config.flow ? s->config.flow->viscosity || s->config.flow->density_diffusion
                                        : s->config.diffusion.has_value();
  return laplacian ? s->config.laplacian_name.c_str() : "";
}

IFPM_API size_t ifpm_scene_laplacian_inconsistent(const ifpm_scene *s) {
  const ifpm::scene::Engine *engine = s ? field_engine(s) : nullptr;
  return engine ? engine->laplacian_inconsistent() : 0;  // Brookshaw's counts none
}

IFPM_API double ifpm_scene_step_seconds(const ifpm_scene *s) {
  return s && s->engine ? s->engine->step_seconds() : 0.0;
}

IFPM_API double ifpm_scene_setup_seconds(const ifpm_scene *s) {
  return s && s->engine ? s->engine->setup_seconds() : 0.0;
}

IFPM_API int ifpm_scene_set_distribution(ifpm_scene *s, const ifpm_scene_distribution *d) {
  static const char *fn = "ifpm_scene_set_distribution";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    if (s->engine) return SCENE_RAISE(IFPM_ESTATE, "%s: the scene has already started", fn);
    if (d == nullptr) {
      s->distribution = std::make_unique<ifpm::scene::Distribution>();
      return IFPM_SUCCESS;
    }
    if (d->size == 0 || d->rank >= d->size)
      return SCENE_RAISE(IFPM_EINVAL, "%s: rank %zu of %zu processes", fn, d->rank, d->size);
    if (d->size > 1 && (!d->allgather || !d->agree))
      return SCENE_RAISE(IFPM_EINVAL, "%s: allgather and agree are required for more than one process", fn);
    s->distribution = std::make_unique<ifpm::scene::Distribution>(*d);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_exchanged_bytes(const ifpm_scene *s, size_t *setup_bytes, size_t *step_bytes) {
  static const char *fn = "ifpm_scene_exchanged_bytes";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    if (setup_bytes) *setup_bytes = s->engine ? s->engine->setup_bytes() : 0;
    if (step_bytes) *step_bytes = s->engine ? s->engine->step_bytes() : 0;
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_has_exact(const ifpm_scene *s) {
  return s && s->config.exact ? 1 : 0;
}

IFPM_API int ifpm_scene_get_exact(ifpm_scene *s, double *u_exact) {
  static const char *fn = "ifpm_scene_get_exact";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    SCENE_REQUIRE_NONNULL(fn, u_exact);
    if (!s->config.exact)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s gives no [output] exact", fn, s->config.name.c_str());
    REQUIRE_STARTED(fn, s);
    const std::vector<double> &exact = field_engine(s)->exact();  // a flow has no [output] exact
    std::copy(exact.begin(), exact.end(), u_exact);
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_errors(ifpm_scene *s, double *l2, double *linf, double *boundary_linf) {
  static const char *fn = "ifpm_scene_errors";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    if (!s->config.exact)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s gives no [output] exact", fn, s->config.name.c_str());
    REQUIRE_STARTED(fn, s);
    const ifpm::scene::ErrorNorms norms = field_engine(s)->errors();
    if (l2) *l2 = norms.l2;
    if (linf) *linf = norms.linf;
    if (boundary_linf) *boundary_linf = norms.next_to_boundary_linf;
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_flow_errors(ifpm_scene *s, double *l1_velocity, double *linf_velocity,
                                   double *l1_pressure) {
  static const char *fn = "ifpm_scene_flow_errors";
  return guarded(fn, [&]() -> int {
    SCENE_REQUIRE_NONNULL(fn, s);
    if (!s->config.flow)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s is not a flow (it has no [flow] section)", fn, s->config.name.c_str());
    if ((l1_velocity || linf_velocity) && !s->config.flow->exact_velocity)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s gives no [exact] velocity (u, v, w)", fn, s->config.name.c_str());
    if (l1_pressure && !s->config.flow->exact_pressure)
      return SCENE_RAISE(IFPM_EINVAL, "%s: %s gives no [exact] p", fn, s->config.name.c_str());
    REQUIRE_STARTED(fn, s);
    const ifpm::scene::FlowErrors errors = flow_engine(s)->errors();
    if (l1_velocity) *l1_velocity = errors.l1_velocity;
    if (linf_velocity) *linf_velocity = errors.linf_velocity;
    if (l1_pressure) *l1_pressure = errors.l1_pressure;
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_scene_get_velocity(const ifpm_scene *s, double *v) {
  static const char *fn = "ifpm_scene_get_velocity";
  return guarded(fn, [&]() -> int {
    return copy_flow(fn, s, v, [](const ifpm::scene::FlowEngine &flow) { return flow.velocity(); });
  });
}

IFPM_API int ifpm_scene_get_pressure(const ifpm_scene *s, double *p) {
  static const char *fn = "ifpm_scene_get_pressure";
  return guarded(fn, [&]() -> int {
    return copy_flow(fn, s, p, [](const ifpm::scene::FlowEngine &flow) { return flow.pressure(); });
  });
}

IFPM_API int ifpm_scene_get_density(const ifpm_scene *s, double *rho) {
  static const char *fn = "ifpm_scene_get_density";
  return guarded(fn, [&]() -> int {
    return copy_flow(fn, s, rho, [](const ifpm::scene::FlowEngine &flow) { return flow.density(); });
  });
}

}  // extern "C"
