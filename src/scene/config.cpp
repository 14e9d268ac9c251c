#include "config.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <initializer_list>

#include "expression.hpp"
#include "layout.hpp"
#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

struct KeySpec {
  const char *section, *key;
  const char *default_value;  // nullptr: none (required or optional, decided when checking)
};

const KeySpec schema[] = {
    {"scene", "dim", nullptr},           {"scene", "method", nullptr},
    {"scene", "kernel", "cubic_spline"}, {"scene", "h_factor", "1.2"},
    {"scene", "laplacian", "auto"},      {"scene", "support_neighbours", "0"},
    {"scene", "support_factor", "1.5"},  {"particles", "layout", nullptr},
    {"particles", "n", nullptr},         {"particles", "lo", nullptr},
    {"particles", "hi", nullptr},        {"particles", "seed", "1"},
    {"particles", "file", nullptr},      {"particles", "volumes", "auto"},
    {"field", "initial", nullptr},
    {"effects", "diffusion", nullptr},   {"effects", "advection", nullptr},
    {"effects", "reaction", nullptr},    {"effects", "source", nullptr},
    {"boundary", "dirichlet", nullptr},  {"boundary", "neumann", nullptr},
    {"time", "t_end", nullptr},          {"time", "dt", "auto"},
    {"time", "integrator", "rk4"},       {"output", "every", "10"},
    {"output", "vtk", nullptr},          {"output", "csv", nullptr},
    {"output", "exact", nullptr},
};

const char *const section_names[] = {"scene", "particles", "field", "effects", "boundary", "time", "output"};

// Largest particle count a scene may ask for (muparser evaluates with an int count).
constexpr std::size_t max_particles = 100000000;

std::string shortest(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

bool is_section(const std::string &name) {
  for (const char *section : section_names)
    if (name == section) return true;
  return false;
}

bool is_key(const std::string &section, const std::string &key) {
  for (const KeySpec &spec : schema)
    if (section == spec.section && key == spec.key) return true;
  return false;
}

std::string keys_of(const std::string &section) {
  std::string list;
  for (const KeySpec &spec : schema)
    if (section == spec.section) list += std::string(list.empty() ? "" : ", ") + spec.key;
  return list;
}

std::string sections_list() {
  std::string list;
  for (const char *section : section_names) list += std::string(list.empty() ? "" : ", ") + section;
  return list;
}

// One key's value and where it came from ("heat.ini:7", "heat.ini (override)").
struct Setting {
  std::string section, key, value, origin;
};

[[noreturn]] void fail(const Setting &setting, const std::string &problem) {
  throw SceneError(setting.origin + ": [" + setting.section + "] " + setting.key + ": " + problem);
}

// Whitespace- or comma-separated words of a value.
std::vector<std::string> words(const std::string &value) {
  std::vector<std::string> out;
  std::string word;
  for (char c : value) {
    if (c == ' ' || c == '\t' || c == ',') {
      if (!word.empty()) out.push_back(word);
      word.clear();
    } else {
      word += c;
    }
  }
  if (!word.empty()) out.push_back(word);
  return out;
}

// Locale-independent, whole-word conversion: "0.5" is a number whatever the C locale says.
double number_of(const Setting &setting, const std::string &word) {
  const char *begin = word.data(), *end = begin + word.size();
  if (begin != end && *begin == '+') ++begin;  // from_chars refuses a leading '+'
  double value = 0;
  const auto [stop, status] = std::from_chars(begin, end, value);
  if (status == std::errc::result_out_of_range) fail(setting, "'" + word + "' is out of range");
  if (status != std::errc() || stop != end) fail(setting, "'" + word + "' is not a number");
  if (!std::isfinite(value)) fail(setting, "'" + word + "' is not a finite number");
  return value;
}

unsigned long long whole_of(const Setting &setting, const std::string &word) {
  const char *begin = word.data(), *end = begin + word.size();
  if (begin != end && *begin == '+') ++begin;
  unsigned long long value = 0;
  const auto [stop, status] = std::from_chars(begin, end, value);
  if (status == std::errc::result_out_of_range) fail(setting, "'" + word + "' is out of range");
  if (status != std::errc() || stop != end) fail(setting, "'" + word + "' is not a whole number >= 0");
  return value;
}

class SceneKeys {
 public:
  SceneKeys(const IniText &text, const std::vector<Override> &overrides) : text_(text) {
    for (const IniSection &section : text.sections)
      if (!is_section(section.name))
        throw SceneError(at(section.line) + ": [" + section.name +
                         "]: unknown section (sections: " + sections_list() + ")");
    std::map<std::string, int> first_line;
    for (const IniEntry &entry : text.entries) {
      const Setting setting{entry.section, entry.key, entry.value, at(entry.line)};
      if (entry.section.empty())
        throw SceneError(at(entry.line) + ": " + entry.key + ": key outside any [section]");
      if (!is_key(entry.section, entry.key))
        fail(setting, "unknown key (keys of [" + entry.section + "]: " + keys_of(entry.section) + ")");
      const std::string full_key = entry.section + "." + entry.key;
      if (first_line.count(full_key))
        fail(setting, "given twice (first on line " + std::to_string(first_line[full_key]) + ")");
      if (entry.value.empty()) fail(setting, "empty value");
      first_line[full_key] = entry.line;
      by_key_[full_key] = setting;
    }
    for (const Override &change : overrides) {
      const std::size_t dot = change.key.find('.');
      const std::string section = change.key.substr(0, dot), key = change.key.substr(dot + 1);
      if (change.value.empty())
        by_key_.erase(change.key);
      else
        by_key_[change.key] = Setting{section, key, change.value, text.name + " (override)"};
    }
    for (const KeySpec &spec : schema) {
      const std::string full_key = std::string(spec.section) + "." + spec.key;
      if (spec.default_value && !by_key_.count(full_key))
        by_key_[full_key] = Setting{spec.section, spec.key, spec.default_value, text.name + " (default)"};
    }
  }

  const Setting *find(const char *section, const char *key) const {
    const auto found = by_key_.find(std::string(section) + "." + key);
    return found == by_key_.end() ? nullptr : &found->second;
  }

  const Setting &require(const char *section, const char *key, const std::string &why = "") const {
    if (const Setting *setting = find(section, key)) return *setting;
    const std::string note =
        has_section(section) ? "" : std::string(" (there is no [") + section + "] section)";
    throw SceneError(section_origin(section) + ": [" + section + "] " + key + ": required key is missing" +
                     why + note);
  }

  bool has_section(const char *section) const {
    for (const IniSection &header : text_.sections)
      if (header.name == section) return true;
    return false;
  }

  // Where a whole section is at fault: its header, or the end of the file.
  std::string section_origin(const char *section) const {
    for (const IniSection &header : text_.sections)
      if (header.name == section) return at(header.line);
    return at(text_.last_line);
  }

  void export_values(Config &config) const {
    for (const auto &[full_key, setting] : by_key_) {
      config.values[full_key] = setting.value;
      config.origins[full_key] = setting.origin;
    }
  }

 private:
  std::string at(int line) const { return text_.name + ":" + std::to_string(line); }
  const IniText &text_;
  std::map<std::string, Setting> by_key_;
};

double positive_number(const Setting &setting) {
  const std::vector<std::string> list = words(setting.value);
  if (list.size() != 1) fail(setting, "expected one number, found " + std::to_string(list.size()));
  const double value = number_of(setting, list[0]);
  if (!(value > 0)) fail(setting, "must be > 0");
  return value;
}

double any_number(const Setting &setting) {
  const std::vector<std::string> list = words(setting.value);
  if (list.size() != 1) fail(setting, "expected one number, found " + std::to_string(list.size()));
  return number_of(setting, list[0]);
}

std::array<double, 3> axis_numbers(const Setting &setting, std::size_t dim) {
  const std::vector<std::string> list = words(setting.value);
  if (list.size() != dim)
    fail(setting, "expected " + std::to_string(dim) + " numbers (one per axis, dim = " + std::to_string(dim) +
                      "), found " + std::to_string(list.size()));
  std::array<double, 3> out{};
  for (std::size_t d = 0; d < dim; ++d) out[d] = number_of(setting, list[d]);
  return out;
}

std::string expression(const Setting &setting, std::size_t dim) {
  const std::string problem = expression_problem(setting.value, dim);
  if (!problem.empty()) fail(setting, problem);
  return setting.value;
}

std::string one_of(const Setting &setting, std::initializer_list<const char *> choices) {
  std::string list;
  for (const char *choice : choices) {
    if (setting.value == choice) return setting.value;
    list += std::string(list.empty() ? "" : ", ") + choice;
  }
  fail(setting, "unknown value '" + setting.value + "' (" + list + ")");
}

void read_scene_section(const SceneKeys &settings, Config &config) {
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
  const Setting &laplacian = settings.require("scene", "laplacian");
  if (laplacian.value == "auto")
    config.laplacian = config.method == ifpm_approx_sph ? LaplacianKind::brookshaw : LaplacianKind::positive;
  else if (laplacian.value == "positive")
    config.laplacian = LaplacianKind::positive;
  else if (laplacian.value == "div_grad")
    config.laplacian = LaplacianKind::div_grad;
  else if (laplacian.value == "brookshaw")
    config.laplacian = LaplacianKind::brookshaw;
  else
    fail(laplacian, "unknown Laplacian '" + laplacian.value + "' (auto, positive, div_grad, brookshaw)");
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
  const std::string integrator = one_of(settings.require("time", "integrator"), {"euler", "rk2", "rk4"});
  config.integrator = integrator == "euler" ? Integrator::euler
                      : integrator == "rk2" ? Integrator::rk2
                                            : Integrator::rk4;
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
  if (const Setting *exact = settings.find("output", "exact")) config.exact = expression(*exact, config.dim);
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
  const SceneKeys settings(text, overrides);
  Config config;
  config.name = text.name;
  read_scene_section(settings, config);
  read_particles_section(settings, text, config);
  read_supports(settings, config);
  config.initial = expression(settings.require("field", "initial"), config.dim);
  read_effects_section(settings, config);
  read_boundary_section(settings, config);
  read_time_section(settings, config);
  read_output_section(settings, config);
  settings.export_values(config);
  return config;
}

}  // namespace ifpm::scene
