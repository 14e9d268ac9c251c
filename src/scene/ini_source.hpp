// Reading a scene's INI text through inih (Debian's libinih), keeping the line of every key and
// section header so that later checks can name them. Nothing here knows the scene's keys.
#ifndef IFPM_SCENE_INI_SOURCE_HPP
#define IFPM_SCENE_INI_SOURCE_HPP

#include <string>
#include <vector>

namespace ifpm::scene {

struct IniEntry {
  std::string section, key, value;
  int line;
};

struct IniSection {
  std::string name;
  int line;
};

struct IniText {
  std::string name;      // the file's path or the caller's name, for messages
  std::string base_dir;  // where relative paths inside the scene are resolved ("" = current directory)
  std::vector<IniSection> sections;  // every [section] header, in order
  std::vector<IniEntry> entries;     // every key = value, in order
  int last_line = 0;
};

// Both throw SceneError naming the file and line of a syntax error (a line that is neither a
// comment, a [section] nor a key = value, or a line too long for inih).
IniText read_ini_file(const std::string &path);
IniText read_ini_string(const std::string &text, const std::string &name);

}  // namespace ifpm::scene

#endif
