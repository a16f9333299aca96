#include "geometry/simd_dispatch.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

namespace omnipolar {
namespace {

constexpr SimdLevel kEvery[] = {SimdLevel::kAuto, SimdLevel::kBaseline, SimdLevel::kAvx2,
                                SimdLevel::kAvx512, SimdLevel::kNeon};

// A level no CPU of this build's architecture has: the other architecture's.
SimdLevel ForeignLevel() { return OMNIPOLAR_SIMD_X86 ? SimdLevel::kNeon : SimdLevel::kAvx2; }

TEST(SimdDispatch, NamesRoundTripAndAreCaseSensitive) {
  for (SimdLevel level : kEvery) EXPECT_EQ(ParseSimdLevel(SimdLevelName(level)), level);
  EXPECT_EQ(ParseSimdLevel("AVX2"), std::nullopt);
  EXPECT_EQ(ParseSimdLevel("sse2"), std::nullopt);
}

TEST(SimdDispatch, TheBaselineIsAlwaysSupportedAndTheOtherArchitecturesLevelsNever) {
  EXPECT_TRUE(CpuSupports(SimdLevel::kBaseline));
  EXPECT_TRUE(CpuSupports(SimdLevel::kAuto));
  EXPECT_FALSE(CpuSupports(ForeignLevel()));
  if (CpuSupports(SimdLevel::kAvx512)) {
    EXPECT_TRUE(CpuSupports(SimdLevel::kAvx2));
  }
  const std::vector<SimdLevel> levels = SupportedSimdLevels();
  ASSERT_FALSE(levels.empty());
  EXPECT_EQ(levels.front(), SimdLevel::kBaseline);
}

TEST(SimdDispatch, TheEnvironmentValueIsACeilingOrAClearError) {
  EXPECT_EQ(SimdCeilingFrom(nullptr), SimdLevel::kAuto);
  EXPECT_EQ(SimdCeilingFrom(""), SimdLevel::kAuto);
  EXPECT_EQ(SimdCeilingFrom("auto"), SimdLevel::kAuto);
  EXPECT_EQ(SimdCeilingFrom("baseline"), SimdLevel::kBaseline);
  for (SimdLevel level : SupportedSimdLevels()) {
    EXPECT_EQ(SimdCeilingFrom(std::string(SimdLevelName(level)).c_str()), level);
  }
  try {
    SimdCeilingFrom("fastest");
    ADD_FAILURE() << "no error for an unknown value";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("OMNIPOLAR_SIMD=fastest"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected auto, baseline"), std::string::npos) << e.what();
  }
  const std::string foreign(SimdLevelName(ForeignLevel()));
  try {
    SimdCeilingFrom(foreign.c_str());
    ADD_FAILURE() << "no error for " << foreign;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("not available here"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("baseline"), std::string::npos) << e.what();
  }
}

TEST(SimdDispatch, AKernelRunsItsWidestBuildWithinTheRequest) {
  using L = SimdLevel;
  // A kernel with only a portable build runs it at every supported request.
  for (SimdLevel level : SupportedSimdLevels())
    EXPECT_EQ(ChooseSimdLevel({L::kBaseline}, level), L::kBaseline);
  EXPECT_EQ(ChooseSimdLevel({L::kBaseline, L::kAvx2, L::kAvx512, L::kNeon}, L::kBaseline),
            L::kBaseline);
  for (SimdLevel level : SupportedSimdLevels()) {
    EXPECT_EQ(ChooseSimdLevel({L::kBaseline, L::kAvx2, L::kAvx512, L::kNeon}, level), level);
  }
  if (CpuSupports(L::kAvx512)) {
    EXPECT_EQ(ChooseSimdLevel({L::kAvx2, L::kBaseline}, L::kAvx512), L::kAvx2);  // below it
  }
  EXPECT_THROW(ChooseSimdLevel({L::kBaseline}, ForeignLevel()), std::invalid_argument);
}

// The process's own OMNIPOLAR_SIMD (ctest runs this suite once more with it set to baseline):
// kAuto obeys it, explicit requests do not.
TEST(SimdDispatch, AutoObeysTheProcessCeiling) {
  using L = SimdLevel;
  const SimdLevel ceiling = SimdCeilingFrom(std::getenv("OMNIPOLAR_SIMD"));
  EXPECT_EQ(SimdCeiling(), ceiling);
  const SimdLevel widest = SupportedSimdLevels().back();
  const SimdLevel expected = ceiling == L::kAuto ? widest : ceiling;
  EXPECT_EQ(ChooseSimdLevel({L::kBaseline, L::kAvx2, L::kAvx512, L::kNeon}), expected);
  EXPECT_EQ(ChooseSimdLevel({L::kBaseline, L::kAvx2, L::kAvx512, L::kNeon}, widest), widest);
}

}  // namespace
}  // namespace omnipolar
