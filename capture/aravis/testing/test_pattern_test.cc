#include "capture/aravis/testing/test_pattern.h"

#include <gtest/gtest.h>

#include <set>

namespace omnipolar::capture::testing {
namespace {

class TestPatternTest : public ::testing::TestWithParam<PatternSource> {};

TEST_P(TestPatternTest, StampsTheFrameIdAndChangesPerFrame) {
  TestPattern p(GetParam(), 256, 256);
  const std::vector<std::uint8_t> a = p.Render(65535, 0, 0, 256, 256, PixelFormat::kMono8);
  const std::vector<std::uint8_t> b = p.Render(1, 0, 0, 256, 256, PixelFormat::kMono8);
  EXPECT_EQ(TestPattern::ReadStamp(a.data()), 65535u);
  EXPECT_EQ(TestPattern::ReadStamp(b.data()), 1u);
  std::size_t differ = 0;
  for (std::size_t i = TestPattern::kStampBytes; i < a.size(); ++i) differ += a[i] != b[i];
  EXPECT_GT(differ, a.size() / 10) << "frames must differ";
  // A catadioptric look: a dark border outside the mirror, a textured disc inside.
  EXPECT_LT(a[256 * 2 + 2], 30);
  std::set<std::uint8_t> levels(a.begin(), a.end());
  EXPECT_GT(levels.size(), 30u);
  EXPECT_EQ(a, p.Render(65535, 0, 0, 256, 256, PixelFormat::kMono8)) << "deterministic";
}

TEST_P(TestPatternTest, ARegionIsACropOfTheFullFrame) {
  TestPattern p(GetParam(), 128, 96);
  const std::vector<std::uint8_t> full = p.Render(7, 0, 0, 128, 96, PixelFormat::kMono16);
  const std::vector<std::uint8_t> crop = p.Render(7, 36, 30, 40, 24, PixelFormat::kMono16);
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 40; ++x) {
      if (y == 0 && x < 4) continue;  // the stamp
      for (int b = 0; b < 2; ++b) {
        ASSERT_EQ(crop[(y * 40 + x) * 2 + b], full[((y + 30) * 128 + x + 36) * 2 + b])
            << x << "," << y;
      }
    }
  }
}

TEST_P(TestPatternTest, EveryFormatFillsItsBytes) {
  TestPattern p(GetParam(), 64, 64);
  for (PixelFormat f :
       {PixelFormat::kMono8, PixelFormat::kMono16, PixelFormat::kRGB8, PixelFormat::kBayerRG8}) {
    const std::vector<std::uint8_t> image = p.Render(3, 0, 0, 64, 64, f);
    EXPECT_EQ(image.size(), 64u * 64u * BytesPerPixel(f));
    EXPECT_EQ(image, p.Render(3, 0, 0, 64, 64, f)) << "deterministic";
  }
}

INSTANTIATE_TEST_SUITE_P(Sources, TestPatternTest,
                         ::testing::Values(PatternSource::kSimRoom, PatternSource::kPolarChecker),
                         [](const ::testing::TestParamInfo<PatternSource>& info) {
                           return info.param == PatternSource::kSimRoom ? "SimRoom"
                                                                        : "PolarChecker";
                         });

}  // namespace
}  // namespace omnipolar::capture::testing
