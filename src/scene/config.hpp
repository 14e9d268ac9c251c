// The keys a scene file may have, and their checking: from the INI text (plus overrides) to a
// Config every other part of the engine can trust. All of a scene's errors that do not depend
// on running it are found here, each naming the file, the line and the key.
#ifndef IFPM_SCENE_CONFIG_HPP
#define IFPM_SCENE_CONFIG_HPP

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <ifpm/ifpm_approx.h>
#include <ifpm/ifpm_kernel.h>

#include "flow_config.hpp"
#include "ini_source.hpp"

namespace ifpm::scene {

enum class Layout { grid, random, file };
// auto: the layout's own (a grid's cells, the file's column, else box volume / n); density: from
// the kernel's number density, V_i = 1 / sum_j W(x_i - x_j; h_i).
enum class Volumes { automatic, density };
enum class BoundaryKind { none, dirichlet, neumann };
// verlet: kick-drift-kick with one evaluation per step (flows only: it needs velocities).
enum class Integrator { euler, rk2, rk4, verlet };
// How diffusion's Laplacian is formed (operators.hpp).
// hessian_trace: the trace of the order-2 Hessian (flows: FPM's and IFPM's default there);
// extrapolated: flows in a periodic box, the combination of that trace and div(grad) with
// order-2 gradients that cancels their leading truncation errors (doc/scenes.md).
enum class LaplacianKind { positive, div_grad, brookshaw, hessian_trace, extrapolated };
inline constexpr const char *laplacian_names[] = {"positive", "div_grad", "brookshaw", "hessian_trace",
                                                  "extrapolated"};

struct Config {
  std::string name;  // the scene's file name, for messages

  // [scene]
  std::size_t dim = 0;
  const ifpm_approx_type *method = nullptr;
  std::string method_name;  // "sph", "fpm" or "ifpm"
  const ifpm_kernel_type *kernel = nullptr;
  double h_factor = 1.2;
  LaplacianKind laplacian = LaplacianKind::positive;  // "auto" resolved by the method
  std::string laplacian_name;
  std::size_t support_neighbours = 0;  // k of IFPM_PARAM_SUPPORT_NEIGHBOURS; 0: h for all
  double support_factor = 1.5;         // IFPM_PARAM_SUPPORT_FACTOR

  // [particles]
  Layout layout = Layout::grid;
  std::vector<std::size_t> grid_counts;  // grid: particles per axis
  std::size_t particle_count = 0;        // every layout: total
  std::array<double, 3> lo{}, hi{};      // the box
  unsigned long seed = 1;
  std::vector<double> file_positions;    // file: particle_count*dim
  std::vector<double> file_volumes;      // file: particle_count, or empty when the file has none
  Volumes volumes = Volumes::automatic;
  unsigned periodic_axes = 0;  // bit d: axis d is periodic, its period hi[d] - lo[d] (flows)
  double jitter = 0;           // largest random offset of a particle, in spacings

  // [flow], its [effects] and [exact]: present for a flow, whose particles move
  std::optional<FlowConfig> flow;

  // [field] (field scenes)
  std::string initial;

  // [effects]: an absent key is an effect not simulated
  std::optional<double> diffusion;
  std::optional<std::array<double, 3>> advection;
  std::optional<double> reaction;
  std::optional<std::string> source;

  // [boundary]
  BoundaryKind boundary = BoundaryKind::none;
  std::string boundary_value;

  // [time]
  double t_end = 0;
  std::optional<double> dt;  // nullopt: auto
  Integrator integrator = Integrator::rk4;

  // [output]
  std::size_t every = 10;
  std::string vtk, csv;
  bool vtk_binary = false;  // output.vtk_encoding: VTK's raw appended binary, else ASCII
  std::optional<std::string> exact;

  // "section.key" -> the value as the scene uses it, defaults included, and where it was given
  // ("heat.ini:12", "heat.ini (override)"), for messages at run time.
  std::map<std::string, std::string> values, origins;

  // "heat.ini:10: [field] initial": how run-time messages name a key.
  std::string where(const std::string &full_key) const;
};

struct Override {
  std::string key;    // "section.key"
  std::string value;  // "" removes the key
};

// True for the "section.key" of a key that scene files may contain.
bool is_known_key(const std::string &full_key);

// Checks everything and returns the scene's configuration; throws SceneError at the first problem.
Config build_config(const IniText &text, const std::vector<Override> &overrides);

}  // namespace ifpm::scene

#endif
