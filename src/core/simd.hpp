// Which build of the hot loops runs: baseline x86-64 (what the library targets) or AVX2, where
// apply's stencil pass and FPM's moment and weight loops are built a second time. Both builds
// do the same multiplications and additions in the same order in every lane and neither fuses
// a multiply with an add (the AVX2 target has no FMA), so their results are the same bits.
#ifndef IFPM_CORE_SIMD_HPP
#define IFPM_CORE_SIMD_HPP

#include <cstdlib>
#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__)
#define IFPM_HAVE_AVX2_BUILD 1
#else
#define IFPM_HAVE_AVX2_BUILD 0
#endif

namespace ifpm {

// True where the AVX2 builds run: decided once per process from the CPU, unless the
// environment variable IFPM_SIMD is "baseline" (which lets the tests compare the two builds,
// and a user rule the AVX2 one out). Inline: one decision for every file that asks.
inline bool use_avx2() {
  static const bool avx2 = [] {
    const char *request = std::getenv("IFPM_SIMD");
    if (request && std::strcmp(request, "baseline") == 0) return false;
#if IFPM_HAVE_AVX2_BUILD
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
#else
    return false;
#endif
  }();
  return avx2;
}

}  // namespace ifpm

#endif
