// Which build of the hot loops runs: baseline x86-64 (what the library targets), AVX2, where
// apply's stencil pass and FPM's moment and weight loops are built a second time, or AVX-512VL,
// where apply's pass for several fields is built a third time (two stencil entries per 512-bit
// register; every build sums a stencil in that pass's order). All builds do the same
// multiplications and additions in the same order in every lane and none fuses a multiply with
// an add (the AVX2 target has no FMA; the AVX-512 functions are compiled with contraction off),
// so their results are the same bits.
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

// The builds, in the order of what they need of the CPU: each level needs the ones before it.
enum class SimdLevel { baseline, avx2, avx512 };

// The highest level the CPU has, decided once per process, capped by the environment variable
// IFPM_SIMD: "baseline" or "avx2" (which lets the tests compare the builds, and a user rule the
// later ones out; any other value caps nothing). Inline: one decision for every file that asks.
inline SimdLevel simd_level() {
  static const SimdLevel level = [] {
    SimdLevel cap = SimdLevel::avx512;
    if (const char *request = std::getenv("IFPM_SIMD")) {
      if (std::strcmp(request, "baseline") == 0) cap = SimdLevel::baseline;
      if (std::strcmp(request, "avx2") == 0) cap = SimdLevel::avx2;
    }
    SimdLevel cpu = SimdLevel::baseline;
#if IFPM_HAVE_AVX2_BUILD
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2")) cpu = SimdLevel::avx2;
    if (cpu == SimdLevel::avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl"))
      cpu = SimdLevel::avx512;
#endif
    return cpu < cap ? cpu : cap;
  }();
  return level;
}

// The level's name, as ifpm_simd_path() reports it.
inline const char *simd_level_name(SimdLevel level) {
  switch (level) {
    case SimdLevel::avx512: return "avx512vl";
    case SimdLevel::avx2: return "avx2";
    default: return "baseline";
  }
}

// True where the AVX2 builds run (AVX-512 CPUs included).
inline bool use_avx2() {
  return simd_level() >= SimdLevel::avx2;
}

// True where apply's AVX-512VL build of the several-field pass runs.
inline bool use_avx512() {
  return simd_level() == SimdLevel::avx512;
}

}  // namespace ifpm

#endif
