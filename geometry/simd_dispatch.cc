#include "geometry/simd_dispatch.h"

#include <cstdlib>
#include <stdexcept>
#include <variant>

#if OMNIPOLAR_SIMD_NEON && defined(__linux__)
#include <asm/hwcap.h>
#include <sys/auxv.h>
#endif

namespace omnipolar {
namespace {

constexpr SimdLevel kNamed[] = {SimdLevel::kAuto, SimdLevel::kBaseline, SimdLevel::kAvx2,
                                SimdLevel::kAvx512, SimdLevel::kNeon};

// Width order within one architecture (x86: baseline < avx2 < avx512; aarch64: baseline <
// neon). Levels of two architectures are never compared: the other's are not supported.
int Rank(SimdLevel level) {
  switch (level) {
    case SimdLevel::kAvx2:
    case SimdLevel::kNeon:
      return 1;
    case SimdLevel::kAvx512:
      return 2;
    default:
      return 0;
  }
}

struct CpuLevels {
  bool avx2 = false, avx512 = false, neon = false;
};

CpuLevels QueryCpu() {
  CpuLevels cpu;
#if OMNIPOLAR_SIMD_X86
  __builtin_cpu_init();
  cpu.avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
             __builtin_cpu_supports("popcnt");
  cpu.avx512 = cpu.avx2 && __builtin_cpu_supports("avx512f") &&
               __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
               __builtin_cpu_supports("avx512dq");
#elif OMNIPOLAR_SIMD_NEON && defined(__linux__)
  cpu.neon = (getauxval(AT_HWCAP) & HWCAP_ASIMD) != 0;
#elif OMNIPOLAR_SIMD_NEON
  cpu.neon = true;  // AdvSIMD is part of every AArch64 profile the compiler targets
#endif
  return cpu;
}

std::string SupportedNames() {
  std::string names;
  for (SimdLevel level : SupportedSimdLevels()) {
    names += (names.empty() ? "" : ", ") + std::string(SimdLevelName(level));
  }
  return names;
}

std::string Unavailable(SimdLevel level) {
  return "SIMD level " + std::string(SimdLevelName(level)) +
         " is not available here: this build and CPU have " + SupportedNames();
}

// The parsed environment: a level, or the message every call throws.
using Ceiling = std::variant<SimdLevel, std::string>;

Ceiling ParseCeiling(const char* value) {
  if (value == nullptr || *value == '\0') return SimdLevel::kAuto;
  const std::optional<SimdLevel> level = ParseSimdLevel(value);
  if (!level) {
    return "OMNIPOLAR_SIMD=" + std::string(value) +
           " names no SIMD level: expected auto, baseline, avx2, avx512 or neon";
  }
  if (!CpuSupports(*level))
    return "OMNIPOLAR_SIMD=" + std::string(value) + ": " + Unavailable(*level);
  return *level;
}

SimdLevel Resolve(const Ceiling& ceiling) {
  if (const auto* message = std::get_if<std::string>(&ceiling)) {
    throw std::invalid_argument(*message);
  }
  return std::get<SimdLevel>(ceiling);
}

}  // namespace

std::string_view SimdLevelName(SimdLevel level) {
  switch (level) {
    case SimdLevel::kAuto:
      return "auto";
    case SimdLevel::kBaseline:
      return "baseline";
    case SimdLevel::kAvx2:
      return "avx2";
    case SimdLevel::kAvx512:
      return "avx512";
    case SimdLevel::kNeon:
      return "neon";
  }
  return "unknown";
}

std::optional<SimdLevel> ParseSimdLevel(std::string_view name) {
  for (SimdLevel level : kNamed) {
    if (name == SimdLevelName(level)) return level;
  }
  return std::nullopt;
}

bool CpuSupports(SimdLevel level) {
  static const CpuLevels cpu = QueryCpu();
  switch (level) {
    case SimdLevel::kAvx2:
      return cpu.avx2;
    case SimdLevel::kAvx512:
      return cpu.avx512;
    case SimdLevel::kNeon:
      return cpu.neon;
    default:
      return true;
  }
}

std::vector<SimdLevel> SupportedSimdLevels() {
  std::vector<SimdLevel> levels;
  for (SimdLevel level :
       {SimdLevel::kBaseline, SimdLevel::kNeon, SimdLevel::kAvx2, SimdLevel::kAvx512}) {
    if (CpuSupports(level)) levels.push_back(level);
  }
  return levels;
}

SimdLevel SimdCeilingFrom(const char* value) { return Resolve(ParseCeiling(value)); }

SimdLevel SimdCeiling() {
  static const Ceiling ceiling = ParseCeiling(std::getenv("OMNIPOLAR_SIMD"));
  return Resolve(ceiling);
}

SimdLevel ChooseSimdLevel(std::initializer_list<SimdLevel> builds, SimdLevel requested) {
  SimdLevel ceiling = requested;
  if (requested == SimdLevel::kAuto) {
    ceiling = SimdCeiling();
  } else if (!CpuSupports(requested)) {
    throw std::invalid_argument(Unavailable(requested));
  }
  SimdLevel chosen = SimdLevel::kBaseline;
  for (SimdLevel build : builds) {
    if (!CpuSupports(build)) continue;
    if (ceiling != SimdLevel::kAuto && Rank(build) > Rank(ceiling)) continue;
    if (Rank(build) > Rank(chosen)) chosen = build;
  }
  return chosen;
}

}  // namespace omnipolar
