#include "core/error.hpp"

#include <atomic>
#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace {

// Long enough for every message the library composes; one that names a caller's long string
// (a scene value, a file name) is cut and ends in "..." so that the cut shows.
constexpr std::size_t message_capacity = 1024;
thread_local char last_message[message_capacity] = "";
thread_local int last_code = IFPM_SUCCESS;
std::atomic<ifpm_error_handler_t *> user_handler{nullptr};

}  // namespace

namespace ifpm {

int raise(int code, const char *file, int line, const char *fmt, ...) {
  va_list args;
  va_start(args, fmt);
  const int length = std::vsnprintf(last_message, sizeof last_message, fmt, args);
  va_end(args);
  if (length >= static_cast<int>(sizeof last_message))
    std::memcpy(last_message + sizeof last_message - 4, "...", 4);
  last_code = code;
  if (ifpm_error_handler_t *handler = user_handler.load()) handler(last_message, file, line, code);
  return code;
}

}  // namespace ifpm

extern "C" {

IFPM_API const char *ifpm_strerror(int ifpm_errno) {
  switch (ifpm_errno) {
    case IFPM_SUCCESS: return "success";
    case IFPM_EINVAL: return "invalid argument";
    case IFPM_EDOM: return "input data out of domain (NaN, Inf or non-positive volume)";
    case IFPM_EBADLEN: return "sizes or dimensions do not match";
    case IFPM_ENOMEM: return "out of memory";
    case IFPM_ESING: return "singular local system and no fallback allowed";
    case IFPM_ESTATE: return "call out of order (e.g. apply before init)";
    default: return "unknown error";
  }
}

IFPM_API const char *ifpm_last_error(void) { return last_message; }

IFPM_API int ifpm_last_errno(void) { return last_code; }

IFPM_API ifpm_error_handler_t *ifpm_set_error_handler(ifpm_error_handler_t *handler) {
  return user_handler.exchange(handler);
}

IFPM_API int ifpm_error(const char *reason, const char *file, int line, int ifpm_errno) {
  if (ifpm_errno == IFPM_SUCCESS) return IFPM_SUCCESS;
  return ifpm::raise(ifpm_errno, file ? file : "", line, "%s", reason ? reason : ifpm_strerror(ifpm_errno));
}

}  // extern "C"
