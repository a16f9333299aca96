#include "capture/frame_queue.h"

#include <gtest/gtest.h>

#include <thread>

namespace omnipolar::capture {
namespace {

Frame Numbered(std::uint64_t sequence) {
  Frame f = AllocateFrame(2, 2, PixelFormat::kMono8);
  f.sequence = sequence;
  return f;
}

TEST(FrameQueue, DropsTheOldestWhenTheReaderFallsBehind) {
  FrameQueue q(2);
  EXPECT_TRUE(q.Push(Numbered(0)));
  EXPECT_TRUE(q.Push(Numbered(1)));
  EXPECT_FALSE(q.Push(Numbered(2)));
  EXPECT_EQ(q.dropped(), 1u);
  EXPECT_EQ(q.Pop(0)->sequence, 1u);
  EXPECT_EQ(q.Pop(0)->sequence, 2u);
  EXPECT_EQ(q.Pop(0).status().code(), ErrorCode::kTimeout);
}

TEST(FrameQueue, WaitsForAProducerAndReportsFailureAfterTheQueuedFrames) {
  FrameQueue q(4);
  std::thread producer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    q.Push(Numbered(7));
    q.Fail(Status(ErrorCode::kDeviceLost, "gone"));
  });
  Result<Frame> f = q.Pop(2000);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->sequence, 7u);
  EXPECT_EQ(q.Pop(2000).status().code(), ErrorCode::kDeviceLost);
  producer.join();
}

}  // namespace
}  // namespace omnipolar::capture
