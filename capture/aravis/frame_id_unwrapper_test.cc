#include "capture/aravis/frame_id_unwrapper.h"

#include <gtest/gtest.h>

namespace omnipolar::capture {
namespace {

TEST(FrameIdUnwrapper, CountsFromZeroAndSeesGaps) {
  FrameIdUnwrapper u;
  EXPECT_EQ(u.Next(100), 0u);
  EXPECT_EQ(u.Next(101), 1u);
  EXPECT_EQ(u.Next(104), 4u);  // 102, 103 lost
  EXPECT_EQ(u.missing(), 2u);
}

TEST(FrameIdUnwrapper, SixteenBitIdsWrapFrom65535To1) {
  // Aravis' fake camera starts near 65400 and skips 0 when it wraps, as GigE Vision 1.x does.
  FrameIdUnwrapper u;
  EXPECT_EQ(u.Next(65534), 0u);
  EXPECT_EQ(u.Next(65535), 1u);
  EXPECT_EQ(u.Next(1), 2u);
  EXPECT_EQ(u.Next(2), 3u);
  EXPECT_EQ(u.missing(), 0u);
}

TEST(FrameIdUnwrapper, LossAcrossTheWrapIsCounted) {
  FrameIdUnwrapper u;
  u.Next(65530);
  EXPECT_EQ(u.Next(3), 8u);  // 65531..65535, 1, 2 lost
  EXPECT_EQ(u.missing(), 7u);
}

TEST(FrameIdUnwrapper, ExtendedIdsDoNotWrapAt16Bits) {
  FrameIdUnwrapper u;
  EXPECT_EQ(u.Next(70000), 0u);
  EXPECT_EQ(u.Next(70001), 1u);
  EXPECT_EQ(u.Next(70003), 3u);
}

TEST(FrameIdUnwrapper, ASmallStepBackIsNotAWrap) {
  // A restarted or reordered stream must not look like 65000 lost frames.
  FrameIdUnwrapper u;
  u.Next(500);
  EXPECT_EQ(u.Next(498), 1u);
  EXPECT_EQ(u.Next(499), 2u);
  EXPECT_EQ(u.missing(), 0u);
}

}  // namespace
}  // namespace omnipolar::capture
