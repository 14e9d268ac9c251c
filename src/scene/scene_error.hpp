// The one exception of the scene engine: a message for the user (file, line, key, problem)
// and the status code it becomes at the C API, where every SceneError is caught.
#ifndef IFPM_SCENE_SCENE_ERROR_HPP
#define IFPM_SCENE_SCENE_ERROR_HPP

#include <stdexcept>
#include <string>

#include <ifpm/ifpm_errno.h>

namespace ifpm::scene {

class SceneError : public std::runtime_error {
 public:
  explicit SceneError(const std::string &message, int code = IFPM_EINVAL)
      : std::runtime_error(message), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

// The approximator refused the field (NaN, Inf, or values about to overflow): the time
// stepping has diverged. The engine adds where and when.
class FieldDiverged : public SceneError {
 public:
  explicit FieldDiverged(const std::string &message) : SceneError(message, IFPM_EDOM) {}
};

}  // namespace ifpm::scene

#endif
