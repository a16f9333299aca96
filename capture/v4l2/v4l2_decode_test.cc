// The decoders on their own: edge cases that the streaming tests do not reach.
#include "capture/v4l2/v4l2_decode.h"

#include <gtest/gtest.h>

#include <vector>

namespace omnipolar::capture {
namespace {

TEST(V4l2Decode, YuyvOddWidthUsesTheLastPairsChroma) {
  // Width 3: two pairs per row; the fourth pixel (Y1 of the second pair) is not delivered.
  const std::vector<std::uint8_t> row = {16, 128, 235, 128, 126, 128, 99, 128};
  Frame f = DecodeYuyv(row.data(), row.size(), 3, 1, YuvRange::kLimited, PixelFormat::kRGB8);
  ASSERT_EQ(f.width, 3);
  ASSERT_EQ(f.stride_bytes, 9u);
  // Neutral chroma: grey, limited range expanded (16 -> 0, 235 -> 255, 126 -> 128).
  const std::vector<int> expected = {0, 0, 0, 255, 255, 255, 128, 128, 128};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f.data[i], expected[i]) << i;
}

TEST(V4l2Decode, YuyvSaturatesOutOfGamutColours) {
  // Y = 235 with Cr = 240: red beyond 255, must clamp rather than wrap.
  const std::vector<std::uint8_t> pair = {235, 128, 235, 240};
  Frame f = DecodeYuyv(pair.data(), pair.size(), 2, 1, YuvRange::kLimited, PixelFormat::kRGB8);
  EXPECT_EQ(f.data[0], 255);
  EXPECT_LT(f.data[1], 255);
}

TEST(V4l2Decode, GreyCopiesRowsWithoutPadding) {
  std::vector<std::uint8_t> src = {1, 2, 3, 0xEE, 4, 5, 6, 0xEE};
  Frame f = DecodeGrey(src.data(), 4, 3, 2);
  ASSERT_EQ(f.size_bytes(), 6u);
  EXPECT_EQ(std::vector<std::uint8_t>(f.data, f.data + 6),
            (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6}));
}

TEST(V4l2Decode, MjpegOfTheWrongSizeOrGarbageFails) {
  const std::vector<std::uint8_t> garbage(100, 0x11);
  Result<Frame> f = DecodeMjpeg(garbage.data(), garbage.size(), 8, 8, PixelFormat::kMono8);
  EXPECT_EQ(f.status().code(), ErrorCode::kIoError);
  Result<Frame> empty = DecodeMjpeg(garbage.data(), 0, 8, 8, PixelFormat::kMono8);
  EXPECT_EQ(empty.status().code(), ErrorCode::kIoError);
}

}  // namespace
}  // namespace omnipolar::capture
