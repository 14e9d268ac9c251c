#include "flow_config.hpp"

#include "config.hpp"
#include "config_keys.hpp"
#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

constexpr const char *component_keys[] = {"u", "v", "w"};

// The dim velocity expressions of section ([flow] or [exact]): all of them, or (optional) none.
std::optional<std::array<std::string, 3>> velocity_keys(const SceneKeys &keys, const char *section,
                                                        std::size_t dim, bool required) {
  std::array<std::string, 3> velocity;
  std::size_t given = 0;
  for (std::size_t d = 0; d < 3; ++d) {
    const Setting *component = keys.find(section, component_keys[d]);
    if (!component) continue;
    if (d >= dim)
      fail(*component, std::string("a velocity component beyond dim = ") + std::to_string(dim) +
                           " (the components are " + (dim == 1 ? "u" : dim == 2 ? "u, v" : "u, v, w") + ")");
    velocity[d] = expression(*component, dim);
    ++given;
  }
  if (given == dim) return velocity;
  if (given == 0 && !required) return std::nullopt;
  for (std::size_t d = 0; d < dim; ++d)
    if (!keys.find(section, component_keys[d]))
      keys.require(section, component_keys[d],
                   std::string(" (one velocity expression per axis: ") +
                       (dim == 1 ? "u" : dim == 2 ? "u, v" : "u, v, w") + ")");
  return velocity;  // not reached
}

double nonnegative(const Setting &setting, const char *why) {
  const double value = any_number(setting);
  if (value < 0) fail(setting, std::string("must be >= 0") + why);
  return value;
}

}  // namespace

bool is_flow(const SceneKeys &keys) {
  return keys.has_section("flow");
}

void read_flow_sections(const SceneKeys &keys, Config &config) {
  keys.refuse_section("field", "a flow carries velocity, pressure and density, not a [field] (remove it)");
  keys.refuse_section("boundary", "flows have no [boundary] conditions yet: make the box periodic");
  for (const char *field_effect : {"diffusion", "advection", "reaction", "source"})
    if (const Setting *effect = keys.find("effects", field_effect))
      fail(*effect, "a field scene's effect; a flow's are pressure, viscosity, body_force, "
                    "density_diffusion and shifting");
  if (const Setting *exact = keys.find("output", "exact"))
    fail(*exact, "a flow's exact solution is given in [exact] (u, v, w, p)");
  if (config.support_neighbours != 0)
    fail(keys.require("scene", "support_neighbours"), "flows use h = h_factor x spacing: must be 0");

  FlowConfig flow;
  flow.density = positive_number(keys.require("flow", "density"));
  const Setting &sound_speed = keys.require("flow", "sound_speed");
  flow.sound_speed = any_number(sound_speed);
  if (!(flow.sound_speed > 0)) fail(sound_speed, "must be > 0");
  flow.background_pressure = any_number(keys.require("flow", "background_pressure"));
  flow.velocity = *velocity_keys(keys, "flow", config.dim, true);
  if (const Setting *pressure = keys.find("flow", "p")) flow.pressure = expression(*pressure, config.dim);

  if (const Setting *pressure = keys.find("effects", "pressure"))
    flow.pressure_force = one_of(*pressure, {"linear", "tait"}) == "tait" ? EquationOfState::tait
                                                                          : EquationOfState::linear;
  if (const Setting *viscosity = keys.find("effects", "viscosity"))
    flow.viscosity = nonnegative(*viscosity, " (kinematic viscosity)");
  if (const Setting *force = keys.find("effects", "body_force")) flow.body_force = axis_numbers(*force, config.dim);
  if (const Setting *diffusion = keys.find("effects", "density_diffusion"))
    flow.density_diffusion = nonnegative(*diffusion, " (delta-SPH's coefficient)");
  if (const Setting *shifting = keys.find("effects", "shifting"))
    flow.shifting = nonnegative(*shifting, " (the shifting coefficient)");
  if (!flow.pressure_force && !flow.viscosity && !flow.body_force && !flow.density_diffusion && !flow.shifting)
    throw SceneError(keys.section_origin("effects") +
                     ": [effects]: a flow without any effect (pressure, viscosity, body_force, "
                     "density_diffusion or shifting)");
  if (flow.pressure && !flow.pressure_force)
    fail(keys.require("flow", "p"), "an initial pressure needs [effects] pressure (its equation of state)");

  flow.exact_velocity = velocity_keys(keys, "exact", config.dim, false);
  if (const Setting *pressure = keys.find("exact", "p")) flow.exact_pressure = expression(*pressure, config.dim);
  config.flow = std::move(flow);
}

void refuse_flow_keys(const SceneKeys &keys) {
  keys.refuse_section("exact", "[exact] belongs to a flow; a field scene's exact solution is [output] exact");
  for (const char *flow_effect : {"pressure", "viscosity", "body_force", "density_diffusion", "shifting"})
    if (const Setting *effect = keys.find("effects", flow_effect))
      fail(*effect, "a flow's effect: add a [flow] section (density, sound_speed, u, ...) or remove it");
  if (const Setting *periodic = keys.find("particles", "periodic"))
    fail(*periodic, "periodic boxes are for flows in this version");
}

}  // namespace ifpm::scene
