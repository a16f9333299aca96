// The v4l2 backend against a real /dev/video* device. Runs only where one exists (a machine
// with a USB camera); on the development and CI machines it is skipped with the reason.
#include <gtest/gtest.h>

#include "capture/v4l2/v4l2_backend.h"

namespace omnipolar::capture {
namespace {

TEST(V4l2RealDevice, StreamsFramesFromTheFirstCaptureNode) {
  if (V4l2DeviceNodes().empty()) GTEST_SKIP() << "no /dev/video* on this machine";
  const std::vector<DeviceInfo> devices = ListV4l2Devices();
  if (devices.empty()) {
    GTEST_SKIP() << "/dev/video* exists but no node is a streaming video capture device";
  }
  Result<std::unique_ptr<Backend>> created =
      CreateV4l2Backend(ParseDeviceUri(devices[0].uri).value());
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  Backend& cam = *created.value();
  Status opened = cam.Open();
  if (opened.code() == ErrorCode::kIoError) {
    GTEST_SKIP() << devices[0].uri << " cannot be opened here: " << opened.ToString();
  }
  ASSERT_TRUE(opened.ok()) << opened.ToString();
  CaptureConfig config;  // the device's current size, Mono8
  Result<Negotiation> n = cam.Configure(config);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  ASSERT_TRUE(cam.Start().ok());
  constexpr int kFirstFrameMs = 3000;  // cameras take a while to start
  Result<Frame> first = cam.WaitFrame(kFirstFrameMs);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  Result<Frame> second = cam.WaitFrame(kFirstFrameMs);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(first->width, cam.config().width);
  EXPECT_EQ(first->format, PixelFormat::kMono8);
  EXPECT_GT(second->sequence, first->sequence);
  EXPECT_GT(second->timestamp_ns, first->timestamp_ns);
  EXPECT_TRUE(cam.Close().ok());
}

}  // namespace
}  // namespace omnipolar::capture
