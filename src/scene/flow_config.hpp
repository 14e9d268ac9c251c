// The keys of a flow: [flow] (the fluid and its initial state), the flow effects of [effects]
// and [exact], read into a FlowConfig by read_flow_sections(), which also refuses what a flow
// cannot have (a [field], a [boundary], field effects).
#ifndef IFPM_SCENE_FLOW_CONFIG_HPP
#define IFPM_SCENE_FLOW_CONFIG_HPP

#include <array>
#include <optional>
#include <string>

namespace ifpm::scene {

struct Config;
class SceneKeys;

// linear: p = c0^2 (rho - rho0) + p_b; tait: p = rho0 c0^2 / 7 ((rho / rho0)^7 - 1) + p_b.
enum class EquationOfState { linear, tait };

struct FlowConfig {
  double density = 1;              // rho0
  double sound_speed = 1;          // c0
  double background_pressure = 0;  // p_b
  std::array<std::string, 3> velocity;  // u, v, w: dim expressions in x, y, z (t = 0)
  std::optional<std::string> pressure;  // initial p; the density starts consistent with it

  // [effects]: an absent key is an effect not simulated
  std::optional<EquationOfState> pressure_force;
  std::optional<double> viscosity;                 // nu
  std::optional<std::array<double, 3>> body_force;
  std::optional<double> density_diffusion;         // delta
  std::optional<double> shifting;                  // A of the shifting velocity

  // [exact]: velocity (all dim components or none) and pressure, in x, y, z, t
  std::optional<std::array<std::string, 3>> exact_velocity;
  std::optional<std::string> exact_pressure;
};

// True if the scene is a flow: it has a [flow] section (or an override of one of its keys).
bool is_flow(const SceneKeys &keys);

// Reads [flow], the flow effects and [exact] into config.flow; throws SceneError naming the key.
// Requires [scene] and [particles] read.
void read_flow_sections(const SceneKeys &keys, Config &config);

// What a field scene cannot have: the flow sections and effects; throws SceneError naming the key.
void refuse_flow_keys(const SceneKeys &keys);

}  // namespace ifpm::scene

#endif
