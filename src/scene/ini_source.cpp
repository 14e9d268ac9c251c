// inih calls its reader once per line and the handler for each key = value right after reading
// that key's line, so a reader that counts lines tells the handler where each key is. The
// reader also strips leading blanks: inih would otherwise read an indented line as the
// continuation of the previous value, which a scene file never means.
#include "ini_source.hpp"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <ini.h>

#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

struct Reader {
  const std::string &text;
  std::size_t position = 0;
  int line = 0;
  int first_long_line = 0;  // first line longer than inih's buffer (0: none)
  IniText &out;
};

// A [name] header as inih reads it: the text between '[' and the first ']'.
void note_section(Reader &reader, const std::string &line) {
  if (line.empty() || line[0] != '[') return;
  const std::size_t close = line.find(']');
  if (close != std::string::npos) reader.out.sections.push_back({line.substr(1, close - 1), reader.line});
}

char *read_line(char *buffer, int size, void *stream) {
  Reader &reader = *static_cast<Reader *>(stream);
  if (reader.position >= reader.text.size()) return nullptr;
  std::size_t end = reader.text.find('\n', reader.position);
  if (end == std::string::npos) end = reader.text.size();
  std::size_t begin = reader.position;
  reader.position = end + 1;
  ++reader.line;
  while (begin < end && (reader.text[begin] == ' ' || reader.text[begin] == '\t')) ++begin;
  std::string line = reader.text.substr(begin, end - begin);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  // inih needs room for the terminator; a longer line would be split into two.
  const std::size_t capacity = static_cast<std::size_t>(size) - 2;
  if (line.size() > capacity) {
    if (reader.first_long_line == 0) reader.first_long_line = reader.line;
    line.resize(capacity);
  }
  note_section(reader, line);
  std::memcpy(buffer, line.c_str(), line.size() + 1);
  return buffer;
}

int on_key(void *user, const char *section, const char *name, const char *value) {
  Reader &reader = *static_cast<Reader *>(user);
  reader.out.entries.push_back({section, name, value ? value : "", reader.line});
  return 1;
}

}  // namespace

IniText read_ini_string(const std::string &text, const std::string &name) {
  IniText out;
  out.name = name;
  Reader reader{text, 0, 0, 0, out};
  const int rc = ini_parse_stream(read_line, &reader, on_key, &reader);
  out.last_line = reader.line;
  if (reader.first_long_line != 0)
    throw SceneError(name + ":" + std::to_string(reader.first_long_line) + ": line is longer than " +
                     std::to_string(ini_max_line - 3) + " characters");
  if (rc == -2) throw SceneError(name + ": out of memory reading the scene", IFPM_ENOMEM);
  if (rc != 0)
    throw SceneError(name + ":" + std::to_string(rc) +
                     ": syntax error: expected a [section], a 'key = value' or a comment");
  return out;
}

IniText read_ini_file(const std::string &path) {
  std::error_code ignored;
  if (std::filesystem::is_directory(path, ignored))
    throw SceneError("cannot read scene file '" + path + "': it is a directory");
  std::ifstream file(path, std::ios::binary);
  if (!file) throw SceneError("cannot open scene file '" + path + "': " + std::strerror(errno));
  std::ostringstream contents;
  contents << file.rdbuf();
  if (file.bad()) throw SceneError("cannot read scene file '" + path + "': " + std::strerror(errno));
  IniText out = read_ini_string(contents.str(), path);
  const std::size_t slash = path.find_last_of('/');
  out.base_dir = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  return out;
}

}  // namespace ifpm::scene
