// The libcamera backend over libcamera's real CameraManager. On the development and CI machines
// it starts and lists zero cameras (no /dev/media*); capture itself runs only where libcamera
// sees a camera and is skipped with the reason otherwise.
#include "capture/libcamera/libcamera_system.h"

#include <gtest/gtest.h>
#include <libcamera/formats.h>

#include <filesystem>
#include <thread>

#include "capture/libcamera/libcamera_backend.h"
#include "capture/libcamera/libcamera_formats.h"

namespace omnipolar::capture {
namespace {

bool HasMediaDevices() {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    if (e.path().filename().string().rfind("media", 0) == 0) return true;
  }
  return false;
}

TEST(LibcameraSystem, FormatConstantsAreLibcamerasOwn) {
  namespace f = libcamera::formats;
  EXPECT_EQ(kLibcameraR8, f::R8.fourcc());
  EXPECT_EQ(kLibcameraRGB888, f::RGB888.fourcc());
  EXPECT_EQ(kLibcameraBGR888, f::BGR888.fourcc());
  EXPECT_EQ(kLibcameraXRGB8888, f::XRGB8888.fourcc());
  EXPECT_EQ(kLibcameraXBGR8888, f::XBGR8888.fourcc());
  EXPECT_EQ(kLibcameraSRGGB8, f::SRGGB8.fourcc());
  EXPECT_EQ(kLibcameraYUYV, f::YUYV.fourcc());
  EXPECT_EQ(kLibcameraMJPEG, f::MJPEG.fourcc());
  EXPECT_EQ(LibcameraFormatName(kLibcameraBGR888), f::BGR888.toString());
}

TEST(LibcameraSystem, TheRealCameraManagerStartsAndListsWhatItSees) {
  LibcameraProvider::Listing listing = SystemLibcameraProvider()->List();
  if (listing.cameras.empty()) {
    EXPECT_FALSE(listing.reason.empty());  // zero cameras come with the reason
  } else {
    EXPECT_TRUE(listing.reason.empty()) << listing.reason;
  }
  if (!HasMediaDevices()) {
    EXPECT_TRUE(listing.cameras.empty());
    EXPECT_NE(listing.reason.find("no /dev/media*"), std::string::npos) << listing.reason;
    EXPECT_TRUE(ListLibcameraDevices().empty());  // no camera: an empty list, not an error
  }
  std::cout << "libcamera here: " << listing.cameras.size() << " camera(s)"
            << (listing.reason.empty() ? "" : "; " + listing.reason) << "\n";
}

TEST(LibcameraSystem, OpeningAnAbsentCameraIsNotFoundWithAClearMessage) {
  Result<std::unique_ptr<Backend>> b =
      CreateLibcameraBackend(ParseDeviceUri("libcamera://nothing").value());
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  Status s = b.value()->Open();
  EXPECT_EQ(s.code(), ErrorCode::kNotFound) << s.ToString();
  EXPECT_NE(s.message().find("no libcamera camera 'nothing'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("cameras: "), std::string::npos) << s.message();
  EXPECT_EQ(b.value()->state(), DeviceState::kClosed);
}

TEST(LibcameraSystem, ConcurrentUsersShareOneCameraManager) {
  // libcamera aborts the process if two CameraManagers live at once; the shared manager must
  // serialise its creation even when listings race.
  std::vector<std::thread> threads;
  std::atomic<int> listed{0};
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 5; ++i) {
        SystemLibcameraProvider()->List();
        ++listed;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(listed.load(), 20);
}

TEST(LibcameraSystem, RealCaptureIsHardwareOnly) {
  LibcameraProvider::Listing listing = SystemLibcameraProvider()->List();
  if (listing.cameras.empty()) {
    GTEST_SKIP() << "libcamera lists no camera on this machine: " << listing.reason;
  }
  Result<std::unique_ptr<Backend>> b =
      CreateLibcameraBackend(ParseDeviceUri(LibcameraUri(listing.cameras[0].id)).value());
  ASSERT_TRUE(b.ok());
  Backend& cam = *b.value();
  ASSERT_TRUE(cam.Open().ok());
  std::optional<Negotiation> chosen;
  for (PixelFormat f : {PixelFormat::kRGB8, PixelFormat::kMono8}) {
    CaptureConfig c;
    c.pixel_format = f;
    c.width = 640;
    c.height = 480;
    Result<Negotiation> n = cam.Configure(c);
    if (n.ok()) {
      chosen = n.value();
      break;
    }
  }
  if (!chosen) GTEST_SKIP() << listing.cameras[0].id << " offers neither RGB8 nor Mono8 here";
  ASSERT_TRUE(cam.Start().ok());
  constexpr int kFirstFrameMs = 3000;  // sensors take a while to start
  Result<Frame> first = cam.WaitFrame(kFirstFrameMs);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  Result<Frame> second = cam.WaitFrame(kFirstFrameMs);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(first->width, cam.config().width);
  EXPECT_GT(second->timestamp_ns, first->timestamp_ns);
  EXPECT_TRUE(cam.Close().ok());
}

}  // namespace
}  // namespace omnipolar::capture
