#include "capture/device_uri.h"

#include <gtest/gtest.h>

namespace omnipolar::capture {
namespace {

TEST(DeviceUri, SchemesTargetsAndQueries) {
  Result<DeviceUri> v4l2 = ParseDeviceUri("v4l2:///dev/video0");
  ASSERT_TRUE(v4l2.ok());
  EXPECT_EQ(v4l2->scheme, "v4l2");
  EXPECT_EQ(v4l2->target, "/dev/video0");
  Result<DeviceUri> sim = ParseDeviceUri("sim://");
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim->target, "");
  Result<DeviceUri> replay = ParseDeviceUri("replay:///data/a%26b?loop=1&speed=2.5&x");
  ASSERT_TRUE(replay.ok());
  EXPECT_EQ(replay->target, "/data/a&b");
  EXPECT_EQ(replay->params.at("loop"), "1");
  EXPECT_EQ(replay->params.at("speed"), "2.5");
  EXPECT_EQ(replay->params.at("x"), "");
}

TEST(DeviceUri, MalformedIsAClearError) {
  for (const char* bad : {"", "video0", "://x", "/dev/video0"}) {
    Result<DeviceUri> r = ParseDeviceUri(bad);
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument) << bad;
    EXPECT_NE(r.status().message().find("scheme://"), std::string::npos);
  }
}

}  // namespace
}  // namespace omnipolar::capture
