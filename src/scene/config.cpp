#include "config.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <initializer_list>

#include "config_keys.hpp"
#include "expression.hpp"
#include "layout.hpp"
#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

// Largest particle count a scene may ask for (muparser evaluates with an int count).
constexpr std::size_t max_particles = 100000000;

void read_scene_section(const SceneKeys &settings, Config &config, bool flow) {
  const Setting &dim = settings.require("scene", "dim");
  const std::vector<std::string> dim_words = words(dim.value);
  if (dim_words.size() != 1)
    fail(dim, "expected one whole number, found " + std::to_string(dim_words.size()));
  const unsigned long long dim_value = whole_of(dim, dim_words[0]);
  if (dim_value < 1 || dim_value > 3) fail(dim, "must be 1, 2 or 3");
  config.dim = static_cast<std::size_t>(dim_value);

  const Setting &method = settings.require("scene", "method");
  std::string methods;
  for (const char *name : {"sph", "fpm", "ifpm"}) {
    if (method.value == name) config.method = ifpm_approx_type_by_name(name), config.method_name = name;
    methods += std::string(methods.empty() ? "" : ", ") + name;
  }
  if (!config.method) fail(method, "unknown method '" + method.value + "' (" + methods + ")");

  const Setting &kernel = settings.require("scene", "kernel");
  std::string kernels;
  for (const char *name : {"cubic_spline", "quintic_spline", "wendland_c2", "gaussian"}) {
    if (kernel.value == name) config.kernel = ifpm_kernel_type_by_name(name);
    kernels += std::string(kernels.empty() ? "" : ", ") + name;
  }
  if (!config.kernel) fail(kernel, "unknown kernel '" + kernel.value + "' (" + kernels + ")");

  config.h_factor = positive_number(settings.require("scene", "h_factor"));

  // auto: SPH's own Brookshaw form; the positive stencil for FPM and IFPM (div(grad), the
  // first-order operator applied twice, is unstable for IFPM and on disordered FPM particles).
  // A flow rebuilds its operators at every stage: FPM and IFPM take the order-2 Hessian's
  // trace, which costs one order-2 init instead of a stencil search (doc/scenes.md).
  const Setting &laplacian = settings.require("scene", "laplacian");
  const bool sph = config.method == ifpm_approx_sph;
  if (laplacian.value == "auto")
    config.laplacian = sph ? LaplacianKind::brookshaw : flow ? LaplacianKind::hessian_trace : LaplacianKind::positive;
  else if (laplacian.value == "positive")
    config.laplacian = LaplacianKind::positive;
  else if (laplacian.value == "div_grad" && !flow)
    config.laplacian = LaplacianKind::div_grad;
  else if (laplacian.value == "brookshaw")
    config.laplacian = LaplacianKind::brookshaw;
  else if (laplacian.value == "hessian_trace" && flow && !sph)
    config.laplacian = LaplacianKind::hessian_trace;
  else if (laplacian.value == "extrapolated" && flow && !sph)
    config.laplacian = LaplacianKind::extrapolated;  // its periodic box is checked with [particles]
  else if ((laplacian.value == "hessian_trace" || laplacian.value == "extrapolated") && flow)
    fail(laplacian, "sph has no order-2 Hessian (auto, positive, brookshaw)");
  else
    fail(laplacian, "unknown Laplacian '" + laplacian.value + "' (" +
                        (flow ? "auto, positive, brookshaw, hessian_trace, extrapolated" : "auto, positive, div_grad, brookshaw") +
                        ")");
  config.laplacian_name = laplacian_names[static_cast<int>(config.laplacian)];

  // Checked against the particle count in read_supports, once the layout is known.
  const Setting &support_factor = settings.require("scene", "support_factor");
  config.support_factor = any_number(support_factor);
  if (!(config.support_factor > 1)) fail(support_factor, "must be > 1");
}

// After the particles: k must leave a k-th neighbour to every particle.
void read_supports(const SceneKeys &settings, Config &config) {
  const Setting &neighbours = settings.require("scene", "support_neighbours");
  const std::vector<std::string> list = words(neighbours.value);
  if (list.size() != 1) fail(neighbours, "expected one whole number, found " + std::to_string(list.size()));
  const unsigned long long k = whole_of(neighbours, list[0]);
  if (k > config.particle_count - 1)
    fail(neighbours, "'" + list[0] + "': there are only " + std::to_string(config.particle_count - 1) +
                         " other particles");
  config.support_neighbours = static_cast<std::size_t>(k);
}

void read_box(const SceneKeys &settings, Config &config, bool required) {
  const Setting *lo = settings.find("particles", "lo"), *hi = settings.find("particles", "hi");
  if (required || lo || hi) {
    const std::string why = required ? "" : " (lo and hi go together)";
    lo = &settings.require("particles", "lo", why);
    hi = &settings.require("particles", "hi", why);
  }
  if (!lo) return;
  config.lo = axis_numbers(*lo, config.dim);
  config.hi = axis_numbers(*hi, config.dim);
  for (std::size_t d = 0; d < config.dim; ++d)
    if (!(config.hi[d] > config.lo[d]))
      fail(*hi, "hi[" + std::to_string(d) + "] = " + shortest(config.hi[d]) + " is not above lo[" +
                    std::to_string(d) + "] = " + shortest(config.lo[d]));
}

void read_particles_section(const SceneKeys &settings, const IniText &text, Config &config) {
  const Setting &layout = settings.require("particles", "layout");
  const std::string kind = one_of(layout, {"grid", "random", "file"});
  config.layout = kind == "grid" ? Layout::grid : kind == "random" ? Layout::random : Layout::file;

  if (config.layout == Layout::grid) {
    const Setting &n = settings.require("particles", "n", " (particles per axis)");
    const std::vector<std::string> list = words(n.value);
    if (list.size() != config.dim)
      fail(n, "expected " + std::to_string(config.dim) + " whole numbers (particles per axis, dim = " +
                  std::to_string(config.dim) + "), found " + std::to_string(list.size()));
    config.particle_count = 1;
    for (const std::string &word : list) {
      const unsigned long long count = whole_of(n, word);
      if (count < 2) fail(n, "'" + word + "': a grid axis needs at least 2 particles (both faces)");
      if (count > max_particles || config.particle_count * count > max_particles)
        fail(n, "more than " + std::to_string(max_particles) + " particles");
      config.grid_counts.push_back(static_cast<std::size_t>(count));
      config.particle_count *= static_cast<std::size_t>(count);
    }
    read_box(settings, config, true);
  } else if (config.layout == Layout::random) {
    const Setting &n = settings.require("particles", "n", " (total number of particles)");
    const std::vector<std::string> list = words(n.value);
    if (list.size() != 1)
      fail(n,
           "expected one whole number (the total for layout = random), found " + std::to_string(list.size()));
    const unsigned long long count = whole_of(n, list[0]);
    if (count < 2) fail(n, "must be at least 2");
    if (count > max_particles) fail(n, "more than " + std::to_string(max_particles) + " particles");
    config.particle_count = static_cast<std::size_t>(count);
    read_box(settings, config, true);
  } else {
    const Setting &file = settings.require("particles", "file", " (layout = file)");
    const std::string path = file.value[0] == '/' ? file.value : text.base_dir + file.value;
    try {
      read_particle_file(path, config.dim, config.file_positions, config.file_volumes);
    } catch (const SceneError &error) {
      fail(file, error.what());
    }
    config.particle_count = config.file_positions.size() / config.dim;
    if (config.particle_count > max_particles)
      fail(file, "more than " + std::to_string(max_particles) + " particles");
    read_box(settings, config, false);
    if (!settings.find("particles", "lo")) {
      if (!bounding_box(config.file_positions, config.dim, config.lo, config.hi))
        fail(file, "the points span no extent along an axis: give lo and hi");
    } else {
      const std::size_t outside = first_outside(config.file_positions, config.dim, config.lo, config.hi);
      if (outside != config.particle_count)
        fail(file, "point " + std::to_string(outside + 1) + " of '" + path + "' lies outside the box lo..hi");
    }
  }
  const Setting &volumes = settings.require("particles", "volumes");
  config.volumes = one_of(volumes, {"auto", "density"}) == "density" ? Volumes::density : Volumes::automatic;
  if (config.volumes == Volumes::density && !config.file_volumes.empty())
    fail(volumes, "density would replace the volumes the file gives: remove their column or say auto");
  const Setting &seed = settings.require("particles", "seed");
  const std::vector<std::string> seed_words = words(seed.value);
  if (seed_words.size() != 1)
    fail(seed, "expected one whole number, found " + std::to_string(seed_words.size()));
  config.seed = static_cast<unsigned long>(whole_of(seed, seed_words[0]));

  const Setting &jitter = settings.require("particles", "jitter");
  config.jitter = any_number(jitter);
  if (!(config.jitter >= 0 && config.jitter < 0.5)) fail(jitter, "must be >= 0 and below 0.5 (spacings)");
  if (const Setting *periodic = settings.find("particles", "periodic")) {
    if (!settings.find("particles", "lo")) fail(*periodic, "a periodic box needs [particles] lo and hi");
    for (const std::string &axis : words(periodic->value)) {
      const std::size_t d = axis == "x" ? 0 : axis == "y" ? 1 : axis == "z" ? 2 : 3;
      if (d == 3) fail(*periodic, "'" + axis + "' is not an axis (x, y, z)");
      if (d >= config.dim) fail(*periodic, "axis " + axis + " is beyond dim = " + std::to_string(config.dim));
      if (config.periodic_axes & (1u << d)) fail(*periodic, "axis " + axis + " is given twice");
      config.periodic_axes |= 1u << d;
    }
  }
  // The extrapolated Laplacian calibrates on a periodic mode of the box (flow_engine.cpp).
  if (config.laplacian == LaplacianKind::extrapolated && config.periodic_axes != (1u << config.dim) - 1u)
    fail(settings.require("scene", "laplacian"),
         "extrapolated needs every axis periodic ([particles] periodic), where it calibrates");
}

void read_effects_section(const SceneKeys &settings, Config &config) {
  if (const Setting *diffusion = settings.find("effects", "diffusion")) {
    config.diffusion = any_number(*diffusion);
    if (*config.diffusion < 0) fail(*diffusion, "must be >= 0 (backward diffusion is ill-posed)");
  }
  if (const Setting *advection = settings.find("effects", "advection"))
    config.advection = axis_numbers(*advection, config.dim);
  if (const Setting *reaction = settings.find("effects", "reaction")) config.reaction = any_number(*reaction);
  if (const Setting *source = settings.find("effects", "source"))
    config.source = expression(*source, config.dim);
  if (!config.diffusion && !config.advection && !config.reaction && !config.source)
    throw SceneError(settings.section_origin("effects") +
                     ": [effects]: no effect given (diffusion, advection, reaction or source)");
}

void read_boundary_section(const SceneKeys &settings, Config &config) {
  const Setting *dirichlet = settings.find("boundary", "dirichlet");
  const Setting *neumann = settings.find("boundary", "neumann");
  if (dirichlet && neumann) fail(*neumann, "give either dirichlet or neumann, not both");
  if (dirichlet) {
    config.boundary = BoundaryKind::dirichlet;
    config.boundary_value = expression(*dirichlet, config.dim);
  } else if (neumann) {
    config.boundary = BoundaryKind::neumann;
    config.boundary_value = expression(*neumann, config.dim);
  }
}

void read_time_section(const SceneKeys &settings, Config &config) {
  config.t_end = positive_number(settings.require("time", "t_end"));
  const Setting &dt = settings.require("time", "dt");
  if (dt.value != "auto") {
    const std::vector<std::string> list = words(dt.value);
    if (list.size() != 1)
      fail(dt, "expected 'auto' or one number, found " + std::to_string(list.size()) + " words");
    const double value = number_of(dt, list[0]);
    if (!(value > 0)) fail(dt, "must be 'auto' or > 0");
    if (config.t_end / value > 1e9) fail(dt, "t_end / dt is more than 10^9 steps");
    config.dt = value;
  }
  const Setting &integrator = settings.require("time", "integrator");
  const std::string name = config.flow ? one_of(integrator, {"euler", "rk2", "rk4", "verlet"})
                                       : one_of(integrator, {"euler", "rk2", "rk4"});
  config.integrator = name == "euler"  ? Integrator::euler
                      : name == "rk2"  ? Integrator::rk2
                      : name == "rk4"  ? Integrator::rk4
                                       : Integrator::verlet;
}

void read_output_section(const SceneKeys &settings, Config &config) {
  const Setting &every = settings.require("output", "every");
  const std::vector<std::string> list = words(every.value);
  if (list.size() != 1) fail(every, "expected one whole number, found " + std::to_string(list.size()));
  const unsigned long long steps = whole_of(every, list[0]);
  if (steps < 1) fail(every, "must be at least 1");
  config.every = static_cast<std::size_t>(steps);
  if (const Setting *vtk = settings.find("output", "vtk")) config.vtk = vtk->value;
  if (const Setting *csv = settings.find("output", "csv")) config.csv = csv->value;
  config.vtk_binary = one_of(settings.require("output", "vtk_encoding"), {"ascii", "binary"}) == "binary";
  if (const Setting *exact = settings.find("output", "exact"); exact && !config.flow)
    config.exact = expression(*exact, config.dim);
}

}  // namespace

std::string Config::where(const std::string &full_key) const {
  const std::size_t dot = full_key.find('.');
  const auto origin = origins.find(full_key);
  return (origin == origins.end() ? name : origin->second) + ": [" + full_key.substr(0, dot) + "] " +
         full_key.substr(dot + 1);
}

bool is_known_key(const std::string &full_key) {
  const std::size_t dot = full_key.find('.');
  if (dot == std::string::npos) return false;
  return is_key(full_key.substr(0, dot), full_key.substr(dot + 1));
}

Config build_config(const IniText &text, const std::vector<Override> &overrides) {
  SceneKeys settings(text, overrides);
  const bool flow = is_flow(settings);
  // A flow's particles move with the fluid: one evaluation per step suffices (doc/scenes.md).
  settings.set_default("time", "integrator", flow ? "verlet" : "rk4");
  // A flow writes many frames of moving particles: binary, 8 bytes a value and no formatting.
  settings.set_default("output", "vtk_encoding", flow ? "binary" : "ascii");
  Config config;
  config.name = text.name;
  read_scene_section(settings, config, flow);
  read_particles_section(settings, text, config);
  read_supports(settings, config);
  if (flow) {
    read_flow_sections(settings, config);
  } else {
    refuse_flow_keys(settings);
    config.initial = expression(settings.require("field", "initial"), config.dim);
    read_effects_section(settings, config);
    read_boundary_section(settings, config);
  }
  read_time_section(settings, config);
  read_output_section(settings, config);
  settings.export_values(config);
  return config;
}

}  // namespace ifpm::scene
