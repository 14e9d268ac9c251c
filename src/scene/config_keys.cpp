#include "config_keys.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "config.hpp"
#include "expression.hpp"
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
    {"time", "integrator", nullptr},     {"output", "every", "10"},
    {"output", "vtk", nullptr},          {"output", "csv", nullptr},
    {"output", "exact", nullptr},
    // flows (flow_config.cpp)
    {"particles", "periodic", nullptr},  {"particles", "jitter", "0"},
    {"flow", "density", nullptr},        {"flow", "sound_speed", nullptr},
    {"flow", "background_pressure", "0"},
    {"flow", "u", nullptr},              {"flow", "v", nullptr},
    {"flow", "w", nullptr},              {"flow", "p", nullptr},
    {"effects", "pressure", nullptr},    {"effects", "viscosity", nullptr},
    {"effects", "body_force", nullptr},  {"effects", "density_diffusion", nullptr},
    {"effects", "shifting", nullptr},
    {"exact", "u", nullptr},             {"exact", "v", nullptr},
    {"exact", "w", nullptr},             {"exact", "p", nullptr},
    {"output", "vtk_encoding", nullptr},
};

const char *const section_names[] = {"scene",    "particles", "field", "flow",  "effects",
                                     "boundary", "time",      "output", "exact"};

bool is_section(const std::string &name) {
  for (const char *section : section_names)
    if (name == section) return true;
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

}  // namespace

std::string shortest(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

bool is_key(const std::string &section, const std::string &key) {
  for (const KeySpec &spec : schema)
    if (section == spec.section && key == spec.key) return true;
  return false;
}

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


SceneKeys::SceneKeys(const IniText &text, const std::vector<Override> &overrides) : text_(text) {
  for (const IniSection &section : text.sections)
    if (!is_section(section.name))
      throw SceneError(at(section.line) + ": [" + section.name + "]: unknown section (sections: " +
                       sections_list() + ")");
  std::map<std::string, int> first_line;
  for (const IniEntry &entry : text.entries) {
    const Setting setting{entry.section, entry.key, entry.value, at(entry.line)};
    if (entry.section.empty()) throw SceneError(at(entry.line) + ": " + entry.key + ": key outside any [section]");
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
      by_key_[full_key] = Setting{spec.section, spec.key, spec.default_value, text.name + " (default)", false};
  }
}

const Setting *SceneKeys::find(const char *section, const char *key) const {
  const auto found = by_key_.find(std::string(section) + "." + key);
  return found == by_key_.end() ? nullptr : &found->second;
}

const Setting &SceneKeys::require(const char *section, const char *key, const std::string &why) const {
  if (const Setting *setting = find(section, key)) return *setting;
  const std::string note = has_section(section) ? "" : std::string(" (there is no [") + section + "] section)";
  throw SceneError(section_origin(section) + ": [" + section + "] " + key + ": required key is missing" + why +
                   note);
}

bool SceneKeys::has_section(const char *section) const {
  for (const IniSection &header : text_.sections)
    if (header.name == section) return true;
  const std::string prefix = std::string(section) + ".";
  for (const auto &[full_key, setting] : by_key_)  // an override may bring a section's first key
    if (full_key.compare(0, prefix.size(), prefix) == 0 && setting.given)
      return true;
  return false;
}

std::string SceneKeys::section_origin(const char *section) const {
  for (const IniSection &header : text_.sections)
    if (header.name == section) return at(header.line);
  return at(text_.last_line);
}

void SceneKeys::refuse_section(const char *section, const std::string &why) const {
  const std::string prefix = std::string(section) + ".";
  for (const auto &[full_key, setting] : by_key_)
    if (full_key.compare(0, prefix.size(), prefix) == 0 && setting.given)
      fail(setting, why);
  if (has_section(section)) throw SceneError(section_origin(section) + ": [" + section + "]: " + why);
}

void SceneKeys::export_values(Config &config) const {
  for (const auto &[full_key, setting] : by_key_) {
    config.values[full_key] = setting.value;
    config.origins[full_key] = setting.origin;
  }
}

void SceneKeys::set_default(const char *section, const char *key, const std::string &value) {
  const std::string full_key = std::string(section) + "." + key;
  if (!by_key_.count(full_key)) by_key_[full_key] = Setting{section, key, value, text_.name + " (default)", false};
}

std::string SceneKeys::at(int line) const {
  return text_.name + ":" + std::to_string(line);
}

}  // namespace ifpm::scene
