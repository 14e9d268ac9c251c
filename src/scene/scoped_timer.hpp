// Adds the wall-clock time of its scope to a counter: the engines' per-effect seconds.
#ifndef IFPM_SCENE_SCOPED_TIMER_HPP
#define IFPM_SCENE_SCOPED_TIMER_HPP

#include <chrono>

namespace ifpm::scene {

class ScopedTimer {
 public:
  explicit ScopedTimer(double &seconds) : seconds_(seconds), start_(std::chrono::steady_clock::now()) {}
  ~ScopedTimer() {
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  ScopedTimer(const ScopedTimer &) = delete;
  ScopedTimer &operator=(const ScopedTimer &) = delete;

 private:
  double &seconds_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace ifpm::scene

#endif
