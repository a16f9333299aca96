// Which instruction set the hot kernels run on: the normal equations of the linear essential
// estimate (geometry/essential_normal_equations.h), the descriptor distances of the matcher
// (pipeline/descriptor_distance.h) and the sim renderer's pixel kernel
// (capture/sim/scene_renderer.h). One choice for all three, here in the lowest layer.
//
// Builds. Each kernel is compiled several times from one source:
//   - kBaseline: the portable build, for the architecture's baseline: SSE2 on x86-64, AdvSIMD
//     (NEON, mandatory in AArch64) on aarch64, where GCC's auto-vectoriser uses it unasked. It
//     is compiled on every architecture and is the reference the other builds are tested against.
//   - kAvx2: x86 only, for CPUs with AVX2, FMA and POPCNT (all three come together on every AVX2
//     CPU: Intel Haswell, AMD Excavator and later).
//   - kAvx512: x86 only, AVX-512 F, VL, BW and DQ (Intel Skylake-SP, AMD Zen 4 and later).
//   - kNeon: aarch64 only, NEON intrinsics written by hand where the auto-vectorised baseline
//     leaves speed behind (the Hamming distance's byte popcount, vcntq_u8).
// x86 kernels (target attributes, intrinsics) are compiled only when OMNIPOLAR_SIMD_X86 is 1,
// NEON kernels only when OMNIPOLAR_SIMD_NEON is 1; a kernel without a build for a level runs its
// widest build below it.
//
// Choice. A kernel runs the widest of its builds that the CPU supports and that is not above the
// ceiling. The ceiling is the environment variable OMNIPOLAR_SIMD, read once in the process (at
// its first use, thread-safe; setting it later changes nothing):
//   unset, "" or "auto"       no ceiling: the widest the CPU has;
//   "baseline"                the portable build everywhere;
//   "avx2", "avx512", "neon"  at most that level.
// Decision: a value that names no level, or a level that this build or CPU lacks ("neon" on
// x86-64, "avx512" on a CPU without AVX-512), is an error, not a fallback: every kernel call
// then throws std::invalid_argument (Python: ValueError) naming the value and the levels this
// machine has. A test run that asked for a path must not pass silently on another.
// Kernels resolve their level on the caller's thread, before any parallel loop, so the error
// reaches the caller.
#pragma once

#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#define OMNIPOLAR_SIMD_X86 1
#else
#define OMNIPOLAR_SIMD_X86 0
#endif
#if defined(__aarch64__) && defined(__ARM_NEON)
#define OMNIPOLAR_SIMD_NEON 1
#else
#define OMNIPOLAR_SIMD_NEON 0
#endif

namespace omnipolar {

enum class SimdLevel { kAuto, kBaseline, kAvx2, kAvx512, kNeon };

// "auto", "baseline", "avx2", "avx512", "neon": the names OMNIPOLAR_SIMD takes.
std::string_view SimdLevelName(SimdLevel level);
std::optional<SimdLevel> ParseSimdLevel(std::string_view name);

// Whether this build has the level's kernels for this architecture and the CPU runs them.
// kAuto and kBaseline: always. Cheap (the CPU is asked once).
bool CpuSupports(SimdLevel level);
// The levels CpuSupports, widest last: {kBaseline, kAvx2} on an AVX2 CPU.
std::vector<SimdLevel> SupportedSimdLevels();

// OMNIPOLAR_SIMD's value as a ceiling: kAuto for none. Throws std::invalid_argument on every
// call when the value names no level or one the CPU lacks (see above).
SimdLevel SimdCeiling();
// The same rule on a given value (nullptr: unset), without the environment: for tests.
SimdLevel SimdCeilingFrom(const char* value);

// The build a kernel runs, given the builds it has (`builds`: kBaseline and any of its wider
// ones, in any order). requested = kAuto: the widest build the CPU supports within
// SimdCeiling(). requested = a level: the widest build not above it, the ceiling ignored (an
// explicit request is the caller's, e.g. a test comparing paths); throws std::invalid_argument
// when the CPU lacks the requested level.
SimdLevel ChooseSimdLevel(std::initializer_list<SimdLevel> builds,
                          SimdLevel requested = SimdLevel::kAuto);

}  // namespace omnipolar
