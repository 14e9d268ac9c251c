// The C API's error conventions for the scene engine, on libifpm's public API alone: a scene is
// a layer over libifpm (tools/check_layers.py) and records its errors with ifpm_error(), as any
// binding does. No exception leaves an entry point: a SceneError becomes its code and message,
// bad_alloc IFPM_ENOMEM, anything else an internal IFPM_EINVAL.
#ifndef IFPM_SCENE_SCENE_GUARD_HPP
#define IFPM_SCENE_SCENE_GUARD_HPP

#include <new>

#include <ifpm/ifpm_errno.h>

#include "scene_error.hpp"

namespace ifpm::scene {

// Records the printf-style message as the calling thread's last error (ifpm_error()) and returns
// code, so that callers can write `return raise(...)`.
int raise(int code, const char *file, int line, const char *fmt, ...) __attribute__((format(printf, 4, 5)));

template <class Body>
int guarded(const char *function, Body &&body) noexcept {
  try {
    return body();
  } catch (const SceneError &error) {
    return raise(error.code(), __FILE__, __LINE__, "%s", error.what());
  } catch (const std::bad_alloc &) {
    return raise(IFPM_ENOMEM, __FILE__, __LINE__, "%s: out of memory", function);
  } catch (...) {
    return raise(IFPM_EINVAL, __FILE__, __LINE__, "%s: internal error", function);
  }
}

// The same for functions returning a pointer: NULL on any failure.
template <class T, class Body>
T *guarded_alloc(const char *function, Body &&body) noexcept {
  T *result = nullptr;
  guarded(function, [&]() -> int {
    result = body();
    return IFPM_SUCCESS;
  });
  return result;
}

}  // namespace ifpm::scene

#define SCENE_RAISE(code, ...) ::ifpm::scene::raise((code), __FILE__, __LINE__, __VA_ARGS__)

#define SCENE_REQUIRE_NONNULL(function, arg)                                              \
  do {                                                                                    \
    if ((arg) == nullptr) return SCENE_RAISE(IFPM_EINVAL, "%s: %s is NULL", function, #arg); \
  } while (0)

#endif
