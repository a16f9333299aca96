// The v4l2 backend against FakeV4l2Driver, a test double at the ioctl boundary.
//
// A DOUBLE, NOT A REAL PEER: no real V4L2 device can run on the development and CI machines
// (no camera, and no vivid, v4l2loopback or CUSE: docs/design.md §4). The double uses the real
// linux/videodev2.h structures and ioctl numbers and plays the driver's side of the sequence
// (see v4l2_fake_driver.h); v4l2_real_device_test.cc runs the same backend against a real
// /dev/video* when one exists.
#include "capture/v4l2/v4l2_backend.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <thread>

#include "capture/v4l2/v4l2_fake_driver.h"

namespace omnipolar::capture {
namespace {

using testing::FakeV4l2Driver;
using Event = FakeV4l2Driver::Event;

// Frames the double already holds are handed out at once; this bound only stops a broken
// backend from hanging the test.
constexpr int kFrameWaitMs = 2000;
// A wait that an event must end: reaching half of it means the event never woke the reader.
constexpr int kNeverMs = 60000;

struct Rig {
  std::shared_ptr<FakeV4l2Driver> driver;
  std::unique_ptr<V4l2Backend> backend;
};

Rig MakeRig(FakeV4l2Driver::Settings settings = {}, const std::string& uri = "v4l2:///dev/video0") {
  Rig rig;
  rig.driver = std::make_shared<FakeV4l2Driver>(std::move(settings));
  Result<DeviceUri> parsed = ParseDeviceUri(uri);
  EXPECT_TRUE(parsed.ok());
  Result<V4l2Options> options = V4l2OptionsFromUri(parsed.value());
  EXPECT_TRUE(options.ok()) << options.status().ToString();
  rig.backend = std::make_unique<V4l2Backend>(uri, options.value(), rig.driver->Opener());
  return rig;
}

CaptureConfig Config(int width, int height, PixelFormat format = PixelFormat::kMono8) {
  CaptureConfig c;
  c.width = width;
  c.height = height;
  c.pixel_format = format;
  c.buffer_count = 4;
  return c;
}

// Opens, configures (expecting success) and starts.
void Stream(Rig& rig, const CaptureConfig& config) {
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Configure(config);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  Status started = rig.backend->Start();
  ASSERT_TRUE(started.ok()) << started.ToString();
}

std::string Joined(const std::vector<std::string>& notes) {
  std::string all;
  for (const std::string& n : notes) all += n + "\n";
  return all;
}

// A GREY image as the driver lays it out: rows of `stride` bytes, the padding filled with 0xEE
// so that a backend that copies the padding is caught.
std::vector<std::uint8_t> GreyPayload(int width, int height, std::size_t stride, int seed) {
  std::vector<std::uint8_t> p(stride * height, 0xEE);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      p[y * stride + x] = static_cast<std::uint8_t>(x * 7 + y * 13 + seed);
    }
  }
  return p;
}

Event Good(std::vector<std::uint8_t> payload) {
  Event e;
  e.payload = std::move(payload);
  return e;
}

bool IsSubsequence(const std::vector<std::string>& calls, const std::vector<std::string>& wanted) {
  std::size_t i = 0;
  for (const std::string& c : calls) {
    if (i < wanted.size() && c == wanted[i]) ++i;
  }
  return i == wanted.size();
}

std::int64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// ---------------------------------------------------------------------------------------------
// Open, capabilities, URIs.

TEST(V4l2Backend, OpenReadsTheDriverAndModel) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  EXPECT_EQ(rig.backend->model(), "Fake UVC Camera (uvcvideo)");
  EXPECT_EQ(rig.backend->backend_name(), "v4l2");
  EXPECT_TRUE(
      IsSubsequence(rig.driver->calls(), {"VIDIOC_QUERYCAP", "VIDIOC_ENUM_FMT", "VIDIOC_G_FMT"}));
  EXPECT_EQ(rig.driver->open_handles(), 1);
  EXPECT_TRUE(rig.backend->Close().ok());
  EXPECT_EQ(rig.driver->open_handles(), 0);
}

TEST(V4l2Backend, MissingNodeIsNotFound) {
  Rig rig = MakeRig({}, "v4l2:///dev/video9");
  Status s = rig.backend->Open();
  EXPECT_EQ(s.code(), ErrorCode::kNotFound) << s.ToString();
  EXPECT_NE(s.message().find("/dev/video9"), std::string::npos);
  EXPECT_EQ(rig.backend->state(), DeviceState::kClosed);
}

TEST(V4l2Backend, NonCaptureOrNonStreamingNodesAreRefused) {
  FakeV4l2Driver::Settings metadata;
  metadata.device_caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;  // a UVC metadata node
  Rig meta = MakeRig(metadata);
  Status s = meta.backend->Open();
  EXPECT_EQ(s.code(), ErrorCode::kUnsupported) << s.ToString();
  EXPECT_NE(s.message().find("not a video capture device"), std::string::npos);
  EXPECT_EQ(meta.driver->open_handles(), 0);  // the descriptor was closed again

  FakeV4l2Driver::Settings read_only;
  read_only.device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
  Rig rw = MakeRig(read_only);
  s = rw.backend->Open();
  EXPECT_EQ(s.code(), ErrorCode::kUnsupported) << s.ToString();
  EXPECT_NE(s.message().find("streaming"), std::string::npos);
}

TEST(V4l2Backend, UriParsing) {
  auto options = [](const std::string& text) {
    return V4l2OptionsFromUri(ParseDeviceUri(text).value());
  };
  Result<V4l2Options> ok = options("v4l2:///dev/video3?fourcc=MJPG");
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->path, "/dev/video3");
  EXPECT_EQ(ok->fourcc, V4L2_PIX_FMT_MJPEG);
  EXPECT_EQ(options("v4l2://video0").status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(options("v4l2:///dev/video0?speed=1").status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(options("v4l2:///dev/video0?fourcc=MJPEG").status().code(),
            ErrorCode::kInvalidArgument);
  Result<std::unique_ptr<Backend>> created =
      CreateV4l2Backend(ParseDeviceUri("v4l2:///dev/video0").value());
  ASSERT_TRUE(created.ok());
  EXPECT_EQ(created.value()->uri(), "v4l2:///dev/video0");
}

// ---------------------------------------------------------------------------------------------
// Negotiation.

TEST(V4l2Negotiation, ExactSizeIsValid) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  EXPECT_EQ(n->config.width, 640);
  EXPECT_EQ(n->config.height, 480);
}

TEST(V4l2Negotiation, DriverSizeAnswerIsAnAdjustmentAndValidateChangesNothing) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  const v4l2_pix_format before = rig.driver->format();
  rig.driver->ClearCalls();
  Result<Negotiation> n = rig.backend->Validate(Config(1000, 701));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n->config.width, 992);   // the driver's multiple of 16
  EXPECT_EQ(n->config.height, 700);  // and of 2
  const std::string notes = Joined(n->notes);
  EXPECT_NE(notes.find("width 1000 -> 992"), std::string::npos) << notes;
  EXPECT_NE(notes.find("height 701 -> 700"), std::string::npos) << notes;
  // Validate asked with TRY_FMT only: the device still has its old format.
  const std::vector<std::string> calls = rig.driver->calls();
  EXPECT_EQ(std::count(calls.begin(), calls.end(), "VIDIOC_S_FMT"), 0);
  EXPECT_EQ(rig.driver->format().width, before.width);

  Result<Negotiation> applied = rig.backend->Configure(Config(1000, 701));
  ASSERT_TRUE(applied.ok()) << applied.status().ToString();
  EXPECT_EQ(rig.driver->format().width, 992u);
  EXPECT_EQ(rig.backend->config().width, 992);
}

TEST(V4l2Negotiation, DefaultSizeIsTheDevicesCurrentOne) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(0, 0));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  EXPECT_EQ(n->config.width, 640);
  EXPECT_EQ(n->config.height, 480);
}

TEST(V4l2Negotiation, EinvalForAnUnsupportedFormatIsInvalid) {
  FakeV4l2Driver::Settings settings;
  settings.formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV};
  Rig rig = MakeRig(settings, "v4l2:///dev/video0?fourcc=MJPG");
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kInvalid);
  const std::string notes = Joined(n->notes);
  EXPECT_NE(notes.find("VIDIOC_TRY_FMT MJPG 640x480 refused: Invalid argument"), std::string::npos)
      << notes;
  Result<Negotiation> configured = rig.backend->Configure(Config(640, 480, PixelFormat::kRGB8));
  EXPECT_EQ(configured.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(rig.backend->state(), DeviceState::kOpen);  // nothing changed
}

TEST(V4l2Negotiation, FormatsTheBackendCannotDeliverAreInvalid) {
  FakeV4l2Driver::Settings grey_only;
  grey_only.formats = {V4L2_PIX_FMT_GREY};
  Rig rig = MakeRig(grey_only);
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> rgb = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(rgb.ok());
  EXPECT_EQ(rgb->validity, ConfigValidity::kInvalid);
  EXPECT_NE(Joined(rgb->notes).find("offers GREY; none gives RGB8"), std::string::npos)
      << Joined(rgb->notes);

  for (PixelFormat f : {PixelFormat::kMono16, PixelFormat::kBayerRG8}) {
    Result<Negotiation> n = rig.backend->Validate(Config(640, 480, f));
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(n->validity, ConfigValidity::kInvalid) << PixelFormatName(f);
  }
  CaptureConfig roi = Config(320, 240);
  roi.offset_x = 16;
  EXPECT_EQ(rig.backend->Validate(roi)->validity, ConfigValidity::kInvalid);
  CaptureConfig triggered = Config(320, 240);
  triggered.trigger = TriggerMode::kSoftware;
  EXPECT_EQ(rig.backend->Validate(triggered)->validity, ConfigValidity::kInvalid);
}

TEST(V4l2Negotiation, FrameRateIsRoundedToTheDriversIntervals) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480);
  c.frame_rate_hz = 15.0;
  EXPECT_EQ(rig.backend->Validate(c)->validity, ConfigValidity::kValid);

  c.frame_rate_hz = 25.0;  // listed: 30, 15, 5 -> 30 is nearest
  Result<Negotiation> n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_DOUBLE_EQ(n->config.frame_rate_hz, 30.0);
  EXPECT_EQ(rig.driver->interval().denominator, 30u);

  c.frame_rate_hz = 6.0;
  ASSERT_TRUE(rig.backend->Configure(c).ok());
  EXPECT_EQ(rig.driver->interval().denominator, 5u);
  c.frame_rate_hz = 0.0;  // as fast as the device goes: the fastest listed interval
  n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid);
  EXPECT_EQ(n->config.frame_rate_hz, 0.0);
  EXPECT_EQ(rig.driver->interval().denominator, 30u);
}

TEST(V4l2Negotiation, NoFrameRateControlAdjustsTheRateToZero) {
  FakeV4l2Driver::Settings settings;
  settings.timeperframe = false;
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480);
  c.frame_rate_hz = 30.0;
  Result<Negotiation> n = rig.backend->Validate(c);
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n->config.frame_rate_hz, 0.0);
  EXPECT_NE(Joined(n->notes).find("V4L2_CAP_TIMEPERFRAME"), std::string::npos);
}

TEST(V4l2Negotiation, ExposureIsSetInHundredMicrosecondUnitsAfterManualMode) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480);
  c.exposure_us = 10'000.0;
  Result<Negotiation> v = rig.backend->Validate(c);
  EXPECT_EQ(v->validity, ConfigValidity::kValid) << Joined(v->notes);
  // Validate touched no control.
  EXPECT_EQ(rig.driver->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_APERTURE_PRIORITY);

  ASSERT_TRUE(rig.backend->Configure(c).ok());
  EXPECT_EQ(rig.driver->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(rig.driver->control(V4L2_CID_EXPOSURE_ABSOLUTE), 100);

  c.exposure_us = 12'345.0;
  Result<Negotiation> n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_DOUBLE_EQ(*n->config.exposure_us, 12'300.0);
  EXPECT_EQ(rig.driver->control(V4L2_CID_EXPOSURE_ABSOLUTE), 123);

  c.exposure_us = 1e6;  // beyond the control's 2047 x 100 us
  n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok());
  EXPECT_DOUBLE_EQ(*n->config.exposure_us, 204'700.0);
  EXPECT_EQ(rig.driver->control(V4L2_CID_EXPOSURE_ABSOLUTE), 2047);
}

TEST(V4l2Negotiation, GainIsARawValueAndSaysSo) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480);
  c.gain_db = 40.0;
  Result<Negotiation> n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_NE(Joined(n->notes).find("raw V4L2_CID_GAIN value 40"), std::string::npos);
  EXPECT_EQ(rig.driver->control(V4L2_CID_AUTOGAIN), 0);
  EXPECT_EQ(rig.driver->control(V4L2_CID_GAIN), 40);
}

TEST(V4l2Negotiation, MissingControlsAdjustTheRequestToUnset) {
  FakeV4l2Driver::Settings settings;
  settings.exposure_controls = false;
  settings.gain_control = false;
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480);
  c.exposure_us = 5000.0;
  c.gain_db = 3.0;
  Result<Negotiation> n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_FALSE(n->config.exposure_us.has_value());
  EXPECT_FALSE(n->config.gain_db.has_value());
}

TEST(V4l2Negotiation, WithoutTryFmtTheSetFormatAnswerIsChecked) {
  FakeV4l2Driver::Settings settings;
  settings.try_fmt = false;  // an old driver: VIDIOC_TRY_FMT answers ENOTTY
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  EXPECT_TRUE(rig.backend->Configure(Config(640, 480)).ok());
  // The prediction is the request; S_FMT then answers 992x700 and Configure says so.
  Result<Negotiation> n = rig.backend->Configure(Config(1000, 701));
  EXPECT_EQ(n.status().code(), ErrorCode::kIoError);
  EXPECT_NE(n.status().message().find("VIDIOC_S_FMT answered GREY 992x700"), std::string::npos)
      << n.status().ToString();
  EXPECT_EQ(rig.backend->config().width, 640);  // the configuration kept is the last good one
  EXPECT_EQ(rig.backend->Start().code(), ErrorCode::kWrongState);
}

// ---------------------------------------------------------------------------------------------
// Streaming and pixels.

TEST(V4l2Streaming, TheFullIoctlSequenceRuns) {
  Rig rig = MakeRig();
  CaptureConfig c = Config(640, 480);
  c.frame_rate_hz = 30.0;
  Stream(rig, c);
  rig.driver->Push(Good(GreyPayload(640, 480, 640, 0)));
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  ASSERT_TRUE(rig.backend->Stop().ok());
  ASSERT_TRUE(rig.backend->Close().ok());
  const std::vector<std::string> calls = rig.driver->calls();
  EXPECT_TRUE(IsSubsequence(
      calls, {"VIDIOC_QUERYCAP", "VIDIOC_ENUM_FMT", "VIDIOC_G_FMT", "VIDIOC_G_PARM",
              "VIDIOC_TRY_FMT", "VIDIOC_S_FMT", "VIDIOC_S_PARM", "VIDIOC_REQBUFS",
              "VIDIOC_QUERYBUF", "mmap", "VIDIOC_QBUF", "VIDIOC_STREAMON", "VIDIOC_DQBUF",
              "VIDIOC_QBUF", "VIDIOC_STREAMOFF", "munmap", "VIDIOC_REQBUFS"}));
  EXPECT_EQ(std::count(calls.begin(), calls.end(), "mmap"), 4);
  EXPECT_EQ(std::count(calls.begin(), calls.end(), "munmap"), 4);
  EXPECT_EQ(rig.driver->open_handles(), 0);
}

TEST(V4l2Streaming, GreyFramesArrivePixelExactWithoutTheRowPadding) {
  Rig rig = MakeRig();
  Stream(rig, Config(100, 60));  // the driver makes it 96 x 60, rows padded to 128 bytes
  ASSERT_EQ(rig.backend->config().width, 96);
  const v4l2_pix_format pix = rig.driver->format();
  ASSERT_EQ(pix.bytesperline, 128u);
  rig.driver->Push(Good(GreyPayload(96, 60, 128, 5)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->width, 96);
  EXPECT_EQ(f->height, 60);
  EXPECT_EQ(f->format, PixelFormat::kMono8);
  EXPECT_EQ(f->stride_bytes, 96u);
  EXPECT_TRUE(f->complete);
  EXPECT_EQ(f->device_id, "v4l2:///dev/video0");
  int wrong = 0;
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 96; ++x) {
      wrong += f->data[y * 96 + x] != static_cast<std::uint8_t>(x * 7 + y * 13 + 5);
    }
  }
  EXPECT_EQ(wrong, 0);
}

// BT.601 from its definition (Kr = 0.299, Kb = 0.114), independent of the backend's fixed point.
std::array<int, 3> ReferenceRgb(int y, int u, int v, bool full_range) {
  const double kr = 0.299, kb = 0.114, kg = 1.0 - kr - kb;
  const double luma = full_range ? y : (y - 16) * 255.0 / 219.0;
  const double cb = full_range ? u - 128.0 : (u - 128) * 255.0 / 224.0;
  const double cr = full_range ? v - 128.0 : (v - 128) * 255.0 / 224.0;
  const double r = luma + 2.0 * (1.0 - kr) * cr;
  const double b = luma + 2.0 * (1.0 - kb) * cb;
  const double g = (luma - kr * r - kb * b) / kg;
  auto q = [](double x) { return static_cast<int>(std::clamp(std::lround(x), 0L, 255L)); };
  return {q(r), q(g), q(b)};
}

void CheckYuyvDecode(std::uint32_t quantization, bool full_range) {
  FakeV4l2Driver::Settings settings;
  settings.quantization = quantization;
  Rig rig = MakeRig(settings);
  Stream(rig, Config(48, 16, PixelFormat::kRGB8));  // rows of 96 bytes, padded to 128
  const std::size_t stride = rig.driver->format().bytesperline;
  ASSERT_EQ(stride, 128u);
  const std::uint32_t seed = 20240601;
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> yuyv(stride * 16);
  for (auto& b : yuyv) b = static_cast<std::uint8_t>(rng());
  rig.driver->Push(Good(yuyv));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->format, PixelFormat::kRGB8);
  int worst = 0;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 48; ++x) {
      const std::uint8_t* pair = &yuyv[y * stride + (x / 2) * 4];
      const auto ref = ReferenceRgb(pair[(x % 2) * 2], pair[1], pair[3], full_range);
      for (int c = 0; c < 3; ++c) {
        worst = std::max(worst, std::abs(f->data[y * f->stride_bytes + 3 * x + c] - ref[c]));
      }
    }
  }
  // One level: the backend rounds in 16.16 fixed point, the reference in double.
  EXPECT_LE(worst, 1) << "seed " << seed;
}

TEST(V4l2Streaming, YuyvToRgb8MatchesBt601LimitedRange) {
  CheckYuyvDecode(V4L2_QUANTIZATION_DEFAULT, false);
}

TEST(V4l2Streaming, YuyvToRgb8MatchesBt601FullRangeWhenTheDriverSaysSo) {
  CheckYuyvDecode(V4L2_QUANTIZATION_FULL_RANGE, true);
}

TEST(V4l2Streaming, YuyvToMono8IsTheLuma) {
  FakeV4l2Driver::Settings settings;
  settings.formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};  // no GREY: YUYV is chosen
  Rig rig = MakeRig(settings);
  Stream(rig, Config(32, 16, PixelFormat::kMono8));
  ASSERT_EQ(rig.driver->format().pixelformat, V4L2_PIX_FMT_YUYV);
  const std::size_t stride = rig.driver->format().bytesperline;
  std::vector<std::uint8_t> yuyv(stride * 16);
  for (std::size_t i = 0; i < yuyv.size(); ++i) yuyv[i] = static_cast<std::uint8_t>(i * 31 + 7);
  rig.driver->Push(Good(yuyv));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok());
  int wrong = 0;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) wrong += f->data[y * 32 + x] != yuyv[y * stride + 2 * x];
  }
  EXPECT_EQ(wrong, 0);
}

// A 64 x 48 image in four flat quadrants (red, green, blue, grey) plus a gentle ramp.
cv::Mat QuadrantsBgr() {
  cv::Mat bgr(48, 64, CV_8UC3);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      cv::Vec3b c;
      if (y < 24 && x < 32)
        c = {0, 0, 230};  // red (B, G, R)
      else if (y < 24)
        c = {0, 220, 0};  // green
      else if (x < 32)
        c = {210, 0, 0};  // blue
      else
        c = cv::Vec3b::all(static_cast<uchar>(60 + x));  // grey ramp
      bgr.at<cv::Vec3b>(y, x) = c;
    }
  }
  return bgr;
}

std::vector<std::uint8_t> Jpeg(const cv::Mat& bgr) {
  std::vector<std::uint8_t> bytes;
  EXPECT_TRUE(cv::imencode(".jpg", bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, 95}));
  return bytes;
}

TEST(V4l2Streaming, MjpegIsDecodedToRgb8InRgbOrder) {
  Rig rig = MakeRig({}, "v4l2:///dev/video0?fourcc=MJPG");
  Stream(rig, Config(64, 48, PixelFormat::kRGB8));
  const cv::Mat bgr = QuadrantsBgr();
  rig.driver->Push(Good(Jpeg(bgr)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->width, 64);
  ASSERT_EQ(f->format, PixelFormat::kRGB8);
  auto px = [&](int x, int y, int c) { return int(f->data[y * f->stride_bytes + 3 * x + c]); };
  // Quadrant centres, away from the chroma-subsampled edges: R, G, B in that order.
  constexpr int kJpegTolerance = 10;  // quality 95 on flat areas
  EXPECT_NEAR(px(16, 12, 0), 230, kJpegTolerance);
  EXPECT_NEAR(px(16, 12, 2), 0, kJpegTolerance);
  EXPECT_NEAR(px(48, 12, 1), 220, kJpegTolerance);
  EXPECT_NEAR(px(16, 36, 2), 210, kJpegTolerance);
  EXPECT_NEAR(px(16, 36, 0), 0, kJpegTolerance);
  double error = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const cv::Vec3b o = bgr.at<cv::Vec3b>(y, x);
      error += std::abs(px(x, y, 0) - o[2]) + std::abs(px(x, y, 1) - o[1]) +
               std::abs(px(x, y, 2) - o[0]);
    }
  }
  EXPECT_LT(error / (48 * 64 * 3), 6.0);  // mean error, edges included
}

TEST(V4l2Streaming, MjpegIsDecodedToMono8AsLuma) {
  FakeV4l2Driver::Settings settings;
  settings.formats = {V4L2_PIX_FMT_MJPEG};
  Rig rig = MakeRig(settings);
  Stream(rig, Config(64, 48, PixelFormat::kMono8));
  const cv::Mat bgr = QuadrantsBgr();
  rig.driver->Push(Good(Jpeg(bgr)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->format, PixelFormat::kMono8);
  auto luma = [&](int x, int y) {
    const cv::Vec3b o = bgr.at<cv::Vec3b>(y, x);
    return 0.299 * o[2] + 0.587 * o[1] + 0.114 * o[0];
  };
  for (auto [x, y] : {std::pair{16, 12}, {48, 12}, {16, 36}, {48, 36}}) {
    EXPECT_NEAR(f->data[y * 64 + x], luma(x, y), 8.0) << x << "," << y;
  }
}

TEST(V4l2Streaming, TimestampsAreTheBuffersMonotonicOnes) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  Event stamped = Good(GreyPayload(64, 16, 64, 0));
  stamped.timestamp = timeval{123, 456'789};
  rig.driver->Push(stamped);
  const std::int64_t before = MonotonicNs();
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 0)));  // stamped by the driver now
  Event unknown = Good(GreyPayload(64, 16, 64, 0));
  unknown.timestamp = timeval{1, 0};
  unknown.monotonic_flag = false;  // V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN: stamped at dequeue
  rig.driver->Push(unknown);

  Result<Frame> a = rig.backend->WaitFrame(kFrameWaitMs);
  Result<Frame> b = rig.backend->WaitFrame(kFrameWaitMs);
  Result<Frame> c = rig.backend->WaitFrame(kFrameWaitMs);
  const std::int64_t after = MonotonicNs();
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->timestamp_ns, 123'456'789'000);
  EXPECT_GE(b->timestamp_ns, before - 1000);  // the driver's microseconds truncate
  EXPECT_LE(b->timestamp_ns, after);
  EXPECT_GE(c->timestamp_ns, before);
  EXPECT_LE(c->timestamp_ns, after);
}

TEST(V4l2Streaming, BuffersAreRecycledAndSequencesCountFromZero) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  ASSERT_EQ(rig.driver->allocated_buffers(), 4u);
  constexpr int kFrames = 12;  // three times the buffers: only requeued buffers can carry them
  for (int i = 0; i < kFrames; ++i) rig.driver->Push(Good(GreyPayload(64, 16, 64, i)));
  for (int i = 0; i < kFrames; ++i) {
    Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
    ASSERT_TRUE(f.ok()) << "frame " << i << ": " << f.status().ToString();
    EXPECT_EQ(f->sequence, static_cast<std::uint64_t>(i));
    EXPECT_EQ(f->data[0], static_cast<std::uint8_t>(i));
  }
  EXPECT_EQ(rig.backend->stats().completed, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(rig.backend->stats().failures, 0u);
  EXPECT_EQ(rig.driver->queued_buffers(), 4u);  // every buffer went back to the driver
}

TEST(V4l2Streaming, SequenceGapsCountAsUnderruns) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 0)));
  Event late = Good(GreyPayload(64, 16, 64, 1));
  late.sequence_skip = 3;  // the driver had no free buffer for three frames
  rig.driver->Push(late);
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->sequence, 4u);
  EXPECT_EQ(rig.backend->stats().underruns, 3u);
}

TEST(V4l2Streaming, StopReleasesEverythingAndStartWorksAgain) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  EXPECT_EQ(rig.driver->mapped_buffers(), 4);
  ASSERT_TRUE(rig.backend->Stop().ok());
  EXPECT_FALSE(rig.driver->streaming());
  EXPECT_EQ(rig.driver->mapped_buffers(), 0);
  EXPECT_EQ(rig.driver->allocated_buffers(), 0u);
  ASSERT_TRUE(rig.backend->Start().ok());
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 9)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->sequence, 0u);  // a new stream counts from 0 again
  EXPECT_TRUE(rig.backend->Close().ok());
  EXPECT_EQ(rig.driver->mapped_buffers(), 0);
  EXPECT_EQ(rig.driver->open_handles(), 0);
}

// ---------------------------------------------------------------------------------------------
// Errors.

TEST(V4l2Errors, NoFrameIsATimeoutWithinItsBound) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  const auto t0 = std::chrono::steady_clock::now();
  Result<Frame> f = rig.backend->WaitFrame(40);
  const auto waited = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(f.status().code(), ErrorCode::kTimeout);
  EXPECT_GE(waited, std::chrono::milliseconds(40));  // how soon it returns is not asserted
  EXPECT_EQ(rig.backend->stats().timeouts, 1u);
  EXPECT_EQ(rig.backend->state(), DeviceState::kStreaming);
}

TEST(V4l2Errors, BufferErrorFlagIsAFailureNeverDelivered) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 1)));
  Event corrupt = Good(std::vector<std::uint8_t>(64 * 16, 0x99));
  corrupt.flags = V4L2_BUF_FLAG_ERROR;
  rig.driver->Push(corrupt);
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 3)));
  Result<Frame> a = rig.backend->WaitFrame(kFrameWaitMs);
  Result<Frame> b = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->sequence, 0u);
  EXPECT_EQ(b->sequence, 2u);  // sequence 1 was the corrupt one
  EXPECT_EQ(b->data[0], 3);
  EXPECT_EQ(rig.backend->stats().failures, 1u);
  EXPECT_EQ(rig.backend->stats().completed, 2u);
  EXPECT_EQ(rig.backend->stats().underruns, 0u);
}

TEST(V4l2Errors, ShortPayloadIsAFailure) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  Event truncated = Good(GreyPayload(64, 16, 64, 0));
  truncated.bytesused = 64 * 8;  // half a frame
  rig.driver->Push(truncated);
  Result<Frame> f = rig.backend->WaitFrame(60);
  EXPECT_EQ(f.status().code(), ErrorCode::kTimeout);
  EXPECT_EQ(rig.backend->stats().failures, 1u);
}

TEST(V4l2Errors, UndecodableMjpegIsAFailure) {
  Rig rig = MakeRig({}, "v4l2:///dev/video0?fourcc=MJPG");
  Stream(rig, Config(64, 48, PixelFormat::kRGB8));
  rig.driver->Push(Good(std::vector<std::uint8_t>(500, 0x42)));  // not a JPEG
  rig.driver->Push(Good(Jpeg(QuadrantsBgr())));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->sequence, 1u);
  EXPECT_EQ(rig.backend->stats().failures, 1u);
}

TEST(V4l2Errors, EioOnDequeueIsAFailedFrameAndTheStreamGoesOn) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  Event eio;
  eio.dqbuf_errno = EIO;
  rig.driver->Push(eio);
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 0)));
  Result<Frame> failed = rig.backend->WaitFrame(kFrameWaitMs);
  EXPECT_EQ(failed.status().code(), ErrorCode::kIoError);
  EXPECT_NE(failed.status().message().find("EIO"), std::string::npos);
  EXPECT_EQ(rig.backend->state(), DeviceState::kStreaming);
  EXPECT_EQ(rig.backend->stats().failures, 1u);
  EXPECT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
}

TEST(V4l2Errors, UnplugMidStreamIsDeviceLostWithoutHanging) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 16));
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 0)));
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());

  std::thread unplug([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    rig.driver->Unplug();
  });
  const auto t0 = std::chrono::steady_clock::now();
  Result<Frame> lost = rig.backend->WaitFrame(kNeverMs);
  const auto waited = std::chrono::steady_clock::now() - t0;
  unplug.join();
  EXPECT_EQ(lost.status().code(), ErrorCode::kDeviceLost) << lost.status().ToString();
  EXPECT_LT(waited, std::chrono::milliseconds(kNeverMs / 2));  // woken by the unplug
  EXPECT_EQ(rig.backend->state(), DeviceState::kClosed);
  EXPECT_EQ(rig.driver->mapped_buffers(), 0);  // unmapped even though every ioctl fails
  EXPECT_EQ(rig.driver->open_handles(), 0);

  // Open fails while the node is gone, and works once it is back.
  EXPECT_EQ(rig.backend->Open().code(), ErrorCode::kNotFound);
  rig.driver->Replug();
  Stream(rig, Config(64, 16));
  rig.driver->Push(Good(GreyPayload(64, 16, 64, 4)));
  EXPECT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
}

TEST(V4l2Errors, UnplugWhileConfiguredFailsTheNextCallCleanly) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  ASSERT_TRUE(rig.backend->Configure(Config(64, 16)).ok());
  rig.driver->Unplug();
  Status s = rig.backend->Start();
  EXPECT_EQ(s.code(), ErrorCode::kDeviceLost) << s.ToString();
  EXPECT_EQ(rig.backend->state(), DeviceState::kConfigured);
  EXPECT_TRUE(rig.backend->Close().ok());
  EXPECT_EQ(rig.driver->open_handles(), 0);
}

// ---------------------------------------------------------------------------------------------
// Listing.

TEST(V4l2Listing, OnlyCaptureNodesAreListed) {
  auto camera = std::make_shared<FakeV4l2Driver>();
  FakeV4l2Driver::Settings meta_settings;
  meta_settings.device_caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
  auto metadata = std::make_shared<FakeV4l2Driver>(meta_settings);
  const V4l2Opener camera_open = camera->Opener("/dev/video0");
  const V4l2Opener meta_open = metadata->Opener("/dev/video1");
  V4l2Opener opener = [&](const std::string& path) {
    return path == "/dev/video1" ? meta_open(path) : camera_open(path);
  };
  std::vector<DeviceInfo> devices =
      ListV4l2Devices({"/dev/video0", "/dev/video1", "/dev/video7"}, opener);
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_EQ(devices[0].uri, "v4l2:///dev/video0");
  EXPECT_EQ(devices[0].backend, "v4l2");
  EXPECT_EQ(devices[0].model, "Fake UVC Camera (uvcvideo)");
  EXPECT_EQ(camera->open_handles(), 0);
  EXPECT_EQ(metadata->open_handles(), 0);
}

TEST(V4l2Listing, ThisMachinesListIsItsCaptureNodes) {
  const std::vector<std::string> nodes = V4l2DeviceNodes();
  const std::vector<DeviceInfo> devices = ListV4l2Devices();
  if (nodes.empty()) {
    EXPECT_TRUE(devices.empty());  // no /dev/video*: an empty list, not an error
    return;
  }
  EXPECT_LE(devices.size(), nodes.size());
  for (const DeviceInfo& d : devices) {
    EXPECT_NE(std::find(nodes.begin(), nodes.end(), d.uri.substr(7)), nodes.end()) << d.uri;
  }
}

}  // namespace
}  // namespace omnipolar::capture
