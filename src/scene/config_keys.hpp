// The keys a scene file may have, and how one key's value is read: numbers, words, expressions,
// each refusal naming the file, the line and the key. config.cpp (field scenes) and
// flow_config.cpp (flows) read their sections with these.
#ifndef IFPM_SCENE_CONFIG_KEYS_HPP
#define IFPM_SCENE_CONFIG_KEYS_HPP

#include <array>
#include <cstddef>
#include <initializer_list>
#include <map>
#include <string>
#include <vector>

#include "ini_source.hpp"

namespace ifpm::scene {

struct Config;
struct Override;

// One key's value and where it came from ("heat.ini:7", "heat.ini (override)").
struct Setting {
  std::string section, key, value, origin;
  bool given = true;  // false: the schema's default
};

// True for a "section" / "key" pair that scene files may contain.
bool is_key(const std::string &section, const std::string &key);

// The keys of the file and the overrides, checked against the schema, with the defaults added.
class SceneKeys {
 public:
  SceneKeys(const IniText &text, const std::vector<Override> &overrides);
  const Setting *find(const char *section, const char *key) const;
  const Setting &require(const char *section, const char *key, const std::string &why = "") const;
  bool has_section(const char *section) const;
  // Where a whole section is at fault: its header, or the end of the file.
  std::string section_origin(const char *section) const;
  // Fails on the first key of section given in the file or an override (for sections and keys
  // that one kind of scene has and the other has not).
  void refuse_section(const char *section, const std::string &why) const;
  void export_values(Config &config) const;
  // A default that depends on other keys (a flow's integrator): recorded as "(default)".
  void set_default(const char *section, const char *key, const std::string &value);

 private:
  std::string at(int line) const;
  const IniText &text_;
  std::map<std::string, Setting> by_key_;
};

[[noreturn]] void fail(const Setting &setting, const std::string &problem);
std::string shortest(double value);  // "%g"
// Whitespace- or comma-separated words of a value.
std::vector<std::string> words(const std::string &value);
// Locale-independent, whole-word conversions.
double number_of(const Setting &setting, const std::string &word);
unsigned long long whole_of(const Setting &setting, const std::string &word);
double positive_number(const Setting &setting);
double any_number(const Setting &setting);
std::array<double, 3> axis_numbers(const Setting &setting, std::size_t dim);
std::string expression(const Setting &setting, std::size_t dim);
std::string one_of(const Setting &setting, std::initializer_list<const char *> choices);

}  // namespace ifpm::scene

#endif
