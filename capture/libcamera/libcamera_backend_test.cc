// The libcamera backend's logic against FakeLibcameraCamera, a double at the adapter boundary.
//
// A DOUBLE, NOT A REAL PEER: libcamera's real CameraManager lists zero cameras on the
// development and CI machines (libcamera_system_test.cc runs it), so capture through libcamera
// itself can only be tested on hardware. The double plays libcamera's side of the contract in
// libcamera_camera.h (see libcamera_fake_camera.h).
#include "capture/libcamera/libcamera_backend.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "capture/libcamera/libcamera_fake_camera.h"
#include "capture/libcamera/libcamera_formats.h"

namespace omnipolar::capture {
namespace {

using testing::FakeLibcameraCamera;
using testing::FakeLibcameraProvider;
using Delivery = FakeLibcameraCamera::Delivery;
using FrameStatus = LibcameraCompletion::FrameStatus;

// Frames the double has been given arrive within microseconds; this bound only keeps a broken
// backend from hanging the test.
constexpr int kFrameWaitMs = 2000;
// A wait that an event must end: reaching half of it means the event never woke the reader.
constexpr int kNeverMs = 60000;

struct Rig {
  std::shared_ptr<FakeLibcameraProvider> provider = std::make_shared<FakeLibcameraProvider>();
  std::shared_ptr<FakeLibcameraCamera> camera;
  std::unique_ptr<Backend> backend;
};

Rig MakeRig(FakeLibcameraCamera::Settings settings = {}, const std::string& query = "") {
  Rig rig;
  rig.camera = std::make_shared<FakeLibcameraCamera>(settings);
  rig.provider->cameras.push_back(rig.camera);
  Result<std::unique_ptr<Backend>> b = CreateLibcameraBackend(
      ParseDeviceUri(LibcameraUri(settings.id) + query).value(), rig.provider);
  EXPECT_TRUE(b.ok()) << b.status().ToString();
  rig.backend = std::move(b.value());
  return rig;
}

CaptureConfig Config(int width, int height, PixelFormat format, int buffers = 4) {
  CaptureConfig c;
  c.width = width;
  c.height = height;
  c.pixel_format = format;
  c.buffer_count = buffers;
  return c;
}

void Stream(Rig& rig, const CaptureConfig& config) {
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Configure(config);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  Status s = rig.backend->Start();
  ASSERT_TRUE(s.ok()) << s.ToString();
}

std::string Joined(const std::vector<std::string>& notes) {
  std::string all;
  for (const std::string& n : notes) all += n + "\n";
  return all;
}

// A buffer of the configured stream with pixel (x, y) channel c = f(x, y, c) and the stride
// padding filled with 0xEE.
std::vector<std::uint8_t> Payload(const LibcameraStreamConfig& s, int seed) {
  const int bpp = LibcameraBytesPerPixel(s.fourcc);
  std::vector<std::uint8_t> p(s.frame_size_bytes, 0xEE);
  for (int y = 0; y < s.height; ++y) {
    for (int x = 0; x < s.width; ++x) {
      for (int c = 0; c < bpp; ++c) {
        p[y * s.stride_bytes + x * bpp + c] =
            static_cast<std::uint8_t>(x * 3 + y * 5 + c * 70 + seed);
      }
    }
  }
  return p;
}

Delivery Good(std::vector<std::uint8_t> payload) {
  Delivery d;
  d.payload = std::move(payload);
  return d;
}

// ---------------------------------------------------------------------------------------------
// Open.

TEST(LibcameraBackend, AbsentCameraIsNotFoundWithWhatIsThere) {
  Rig rig = MakeRig();
  Result<std::unique_ptr<Backend>> other =
      CreateLibcameraBackend(ParseDeviceUri("libcamera://nothing").value(), rig.provider);
  ASSERT_TRUE(other.ok());
  Status s = other.value()->Open();
  EXPECT_EQ(s.code(), ErrorCode::kNotFound);
  EXPECT_NE(s.message().find("'nothing'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find(rig.camera->settings().id), std::string::npos) << s.message();

  auto empty = std::make_shared<FakeLibcameraProvider>();
  empty->reason = "no /dev/media* device on this machine";
  Result<std::unique_ptr<Backend>> none =
      CreateLibcameraBackend(ParseDeviceUri("libcamera://nothing").value(), empty);
  s = none.value()->Open();
  EXPECT_EQ(s.code(), ErrorCode::kNotFound);
  EXPECT_NE(s.message().find("cameras: none (no /dev/media* device on this machine)"),
            std::string::npos)
      << s.message();
}

TEST(LibcameraBackend, OpenAcquiresExclusivelyAndCloseReleases) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  EXPECT_TRUE(rig.camera->acquired());
  EXPECT_EQ(rig.backend->model(), "fake477");
  EXPECT_EQ(rig.backend->backend_name(), "libcamera");
  Result<std::unique_ptr<Backend>> second = CreateLibcameraBackend(
      ParseDeviceUri(LibcameraUri(rig.camera->settings().id)).value(), rig.provider);
  Status busy = second.value()->Open();
  EXPECT_EQ(busy.code(), ErrorCode::kIoError);
  EXPECT_NE(busy.message().find("in use"), std::string::npos);
  EXPECT_TRUE(rig.backend->Close().ok());
  EXPECT_FALSE(rig.camera->acquired());
  EXPECT_TRUE(second.value()->Open().ok());  // free again
}

TEST(LibcameraBackend, UrisRoundTripAndParametersAreChecked) {
  const std::string id = "\\_SB_.PCI0-1:1.0-0c45:6366?x%y";
  Result<DeviceUri> uri = ParseDeviceUri(LibcameraUri(id));
  ASSERT_TRUE(uri.ok());
  Result<LibcameraOptions> options = LibcameraOptionsFromUri(uri.value());
  ASSERT_TRUE(options.ok());
  EXPECT_EQ(options->camera_id, id);
  EXPECT_FALSE(options->role.has_value());
  Result<LibcameraOptions> raw =
      LibcameraOptionsFromUri(ParseDeviceUri("libcamera:///base/cam?role=raw").value());
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(raw->role, LibcameraRole::kRaw);
  EXPECT_EQ(
      LibcameraOptionsFromUri(ParseDeviceUri("libcamera://x?role=fast").value()).status().code(),
      ErrorCode::kInvalidArgument);
  EXPECT_EQ(LibcameraOptionsFromUri(ParseDeviceUri("libcamera://x?fps=3").value()).status().code(),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(LibcameraOptionsFromUri(ParseDeviceUri("libcamera://").value()).status().code(),
            ErrorCode::kInvalidArgument);
}

TEST(LibcameraBackend, ListingGivesOpenableUris) {
  Rig rig = MakeRig();
  std::vector<DeviceInfo> devices = ListLibcameraDevices(*rig.provider);
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_EQ(devices[0].backend, "libcamera");
  EXPECT_EQ(devices[0].model, "fake477");
  Result<std::unique_ptr<Backend>> b =
      CreateLibcameraBackend(ParseDeviceUri(devices[0].uri).value(), rig.provider);
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(b.value()->Open().ok());
}

// ---------------------------------------------------------------------------------------------
// Negotiation: validate() results mapped onto ours.

TEST(LibcameraNegotiation, ValidStaysValid) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  EXPECT_EQ(rig.camera->configured().fourcc, 0u);  // Validate configured nothing
  ASSERT_TRUE(rig.backend->Configure(Config(640, 480, PixelFormat::kRGB8)).ok());
  EXPECT_EQ(rig.camera->configured().fourcc, kLibcameraBGR888);  // R, G, B in memory
  EXPECT_EQ(rig.camera->configured().role, LibcameraRole::kViewfinder);
}

TEST(LibcameraNegotiation, AdjustedSizesAndBuffersBecomeNotes) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(1001, 701, PixelFormat::kMono8, 10));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n->config.width, 1000);
  EXPECT_EQ(n->config.height, 700);
  EXPECT_EQ(n->config.buffer_count, 6);
  const std::string notes = Joined(n->notes);
  EXPECT_NE(notes.find("width 1001 -> 1000"), std::string::npos) << notes;
  EXPECT_NE(notes.find("height 701 -> 700"), std::string::npos) << notes;
  EXPECT_NE(notes.find("buffer_count 10 -> 6"), std::string::npos) << notes;
}

TEST(LibcameraNegotiation, DefaultSizeIsTheRolesDefault) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(0, 0, PixelFormat::kMono8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  EXPECT_EQ(n->config.width, 640);
  EXPECT_EQ(n->config.height, 480);
}

TEST(LibcameraNegotiation, AnotherFormatThatGivesThePixelsIsANoteNotAnAdjustment) {
  FakeLibcameraCamera::Settings settings;
  settings.formats = {kLibcameraXRGB8888, kLibcameraYUYV};  // what a Raspberry Pi ISP offers
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  EXPECT_NE(Joined(n->notes).find("delivers XRGB8888, converted to RGB8"), std::string::npos)
      << Joined(n->notes);
}

TEST(LibcameraNegotiation, AnUnexplainedAdjustmentIsStillAdjusted) {
  FakeLibcameraCamera::Settings settings;
  settings.adjust_colour_space = true;
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_NE(Joined(n->notes).find("colour space"), std::string::npos);
}

TEST(LibcameraNegotiation, InvalidFromValidateIsInvalid) {
  FakeLibcameraCamera::Settings settings;
  settings.raw_formats = {};  // no raw stream: validate() of the Raw role is Invalid
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kBayerRG8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kInvalid);
  EXPECT_NE(Joined(n->notes).find("validate() refused SRGGB8 640x480 for the raw role"),
            std::string::npos)
      << Joined(n->notes);
  EXPECT_EQ(rig.backend->Configure(Config(640, 480, PixelFormat::kBayerRG8)).status().code(),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(rig.backend->state(), DeviceState::kOpen);
}

TEST(LibcameraNegotiation, BayerUsesTheRawRoleAndTheUriCanChooseTheRole) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  ASSERT_TRUE(rig.backend->Configure(Config(640, 480, PixelFormat::kBayerRG8)).ok());
  EXPECT_EQ(rig.camera->configured().role, LibcameraRole::kRaw);
  EXPECT_EQ(rig.camera->configured().fourcc, kLibcameraSRGGB8);

  FakeLibcameraCamera::Settings settings;
  settings.id = "/base/other";
  Rig video = MakeRig(settings, "?role=video");
  ASSERT_TRUE(video.backend->Open().ok());
  ASSERT_TRUE(video.backend->Configure(Config(640, 480, PixelFormat::kMono8)).ok());
  EXPECT_EQ(video.camera->configured().role, LibcameraRole::kVideoRecording);
}

TEST(LibcameraNegotiation, AUvcCameraOfferingYuyvAndMjpegIsInvalidWithAHint) {
  FakeLibcameraCamera::Settings settings;
  settings.formats = {kLibcameraYUYV, kLibcameraMJPEG};
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  Result<Negotiation> n = rig.backend->Validate(Config(640, 480, PixelFormat::kRGB8));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kInvalid);
  const std::string notes = Joined(n->notes);
  EXPECT_NE(notes.find("the camera offers YUYV"), std::string::npos) << notes;
  EXPECT_NE(notes.find("v4l2:///dev/videoN"), std::string::npos) << notes;
}

TEST(LibcameraNegotiation, WhatTheBackendCannotDoIsInvalid) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  EXPECT_EQ(rig.backend->Validate(Config(640, 480, PixelFormat::kMono16))->validity,
            ConfigValidity::kInvalid);
  CaptureConfig roi = Config(640, 480, PixelFormat::kMono8);
  roi.offset_y = 8;
  EXPECT_EQ(rig.backend->Validate(roi)->validity, ConfigValidity::kInvalid);
  CaptureConfig triggered = Config(640, 480, PixelFormat::kMono8);
  triggered.trigger = TriggerMode::kSoftware;
  EXPECT_EQ(rig.backend->Validate(triggered)->validity, ConfigValidity::kInvalid);
}

TEST(LibcameraNegotiation, ControlsAreClampedToTheCamerasRanges) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480, PixelFormat::kMono8);
  c.frame_rate_hz = 30.0;  // 33333 us: within the rate tolerance, so valid
  c.exposure_us = 5000.0;
  c.gain_db = 6.0;
  Result<Negotiation> n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->validity, ConfigValidity::kValid) << Joined(n->notes);
  ASSERT_TRUE(rig.backend->Start().ok());
  const LibcameraStartControls sent = rig.camera->start_controls();
  EXPECT_EQ(sent.frame_duration_us, 33'333);
  EXPECT_EQ(sent.exposure_time_us, 5000);
  ASSERT_TRUE(sent.analogue_gain.has_value());
  EXPECT_NEAR(*sent.analogue_gain, std::pow(10.0, 6.0 / 20.0), 1e-5);
  ASSERT_TRUE(rig.backend->Stop().ok());

  c.frame_rate_hz = 200.0;  // faster than the camera's 8333 us minimum
  c.exposure_us = 1e6;      // beyond 100 ms
  c.gain_db = 30.0;         // 31.6x, beyond 16x
  n = rig.backend->Configure(c);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_NEAR(n->config.frame_rate_hz, 1e6 / 8333.0, 1e-9);
  EXPECT_DOUBLE_EQ(*n->config.exposure_us, 100'000.0);
  EXPECT_NEAR(*n->config.gain_db, 20.0 * std::log10(16.0), 1e-9);
  EXPECT_EQ(n->notes.size(), 3u) << Joined(n->notes);
}

TEST(LibcameraNegotiation, MissingControlsAdjustToUnset) {
  FakeLibcameraCamera::Settings settings;
  settings.limits = {};
  Rig rig = MakeRig(settings);
  ASSERT_TRUE(rig.backend->Open().ok());
  CaptureConfig c = Config(640, 480, PixelFormat::kMono8);
  c.frame_rate_hz = 30.0;
  c.exposure_us = 5000.0;
  c.gain_db = 6.0;
  Result<Negotiation> n = rig.backend->Validate(c);
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n->config.frame_rate_hz, 0.0);
  EXPECT_FALSE(n->config.exposure_us.has_value());
  EXPECT_FALSE(n->config.gain_db.has_value());
}

// ---------------------------------------------------------------------------------------------
// Streaming: requests, completions, frames.

TEST(LibcameraStreaming, Mono8FramesArrivePixelExactAndRequestsAreRecycled) {
  Rig rig = MakeRig();
  Stream(rig, Config(104, 40, PixelFormat::kMono8));  // stride 128: rows padded
  const LibcameraStreamConfig s = rig.camera->configured();
  ASSERT_EQ(s.fourcc, kLibcameraR8);
  ASSERT_EQ(s.stride_bytes, 128u);
  EXPECT_EQ(rig.camera->allocated(), 4);
  EXPECT_EQ(rig.camera->queued(), 4);  // every request queued at Start

  constexpr int kFrames = 12;  // three rounds of the four requests: only recycled ones carry them
  for (int i = 0; i < kFrames; ++i) {
    Delivery d = Good(Payload(s, i));
    d.timestamp_ns = 1'000'000'000ull + i * 33'333'333ull;
    rig.camera->Deliver(d);  // one at a time: the reader keeps up, so nothing is dropped
    Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
    ASSERT_TRUE(f.ok()) << "frame " << i << ": " << f.status().ToString();
    EXPECT_EQ(f->sequence, static_cast<std::uint64_t>(i));
    EXPECT_EQ(f->timestamp_ns, static_cast<std::int64_t>(1'000'000'000ll + i * 33'333'333ll));
    EXPECT_EQ(f->format, PixelFormat::kMono8);
    EXPECT_EQ(f->stride_bytes, 104u);
    EXPECT_EQ(f->device_id, LibcameraUri(rig.camera->settings().id));
    int wrong = 0;
    for (int y = 0; y < 40; ++y) {
      for (int x = 0; x < 104; ++x) {
        wrong += f->data[y * 104 + x] != static_cast<std::uint8_t>(x * 3 + y * 5 + i);
      }
    }
    ASSERT_EQ(wrong, 0) << "frame " << i;
  }
  EXPECT_EQ(rig.camera->queue_calls(), 4 + kFrames);  // each completion queued again
  EXPECT_EQ(rig.camera->refused_queues(), 0);
  EXPECT_EQ(rig.backend->stats().completed, static_cast<std::uint64_t>(kFrames));
}

// One RGB8 frame from a camera that only offers `fourcc`; pixel values checked channel by
// channel against the layout of that format.
void CheckRgbFrom(std::uint32_t fourcc, int r_at, int g_at, int b_at) {
  FakeLibcameraCamera::Settings settings;
  settings.formats = {fourcc};
  Rig rig = MakeRig(settings);
  Stream(rig, Config(64, 32, PixelFormat::kRGB8));
  const LibcameraStreamConfig s = rig.camera->configured();
  ASSERT_EQ(s.fourcc, fourcc);
  rig.camera->Deliver(Good(Payload(s, 0)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->format, PixelFormat::kRGB8);
  int wrong = 0;
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 64; ++x) {
      const std::uint8_t* px = f->data + y * f->stride_bytes + 3 * x;
      auto at = [&](int c) { return static_cast<std::uint8_t>(x * 3 + y * 5 + c * 70); };
      wrong += px[0] != at(r_at) || px[1] != at(g_at) || px[2] != at(b_at);
    }
  }
  EXPECT_EQ(wrong, 0) << LibcameraFormatName(fourcc);
}

TEST(LibcameraStreaming, RgbFormatsGiveRgbOrder) {
  // Memory order of each format: BGR888 = R,G,B; RGB888 = B,G,R; XBGR8888 = R,G,B,X;
  // XRGB8888 = B,G,R,X.
  CheckRgbFrom(kLibcameraBGR888, 0, 1, 2);
  CheckRgbFrom(kLibcameraRGB888, 2, 1, 0);
  CheckRgbFrom(kLibcameraXBGR8888, 0, 1, 2);
  CheckRgbFrom(kLibcameraXRGB8888, 2, 1, 0);
}

TEST(LibcameraStreaming, MetadataExposureAndGainReachTheFrame) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  Delivery d = Good(Payload(rig.camera->configured(), 0));
  d.exposure_time_us = 8000;
  d.analogue_gain = 2.0;
  rig.camera->Deliver(d);
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok());
  EXPECT_DOUBLE_EQ(f->exposure_us, 8000.0);
  EXPECT_NEAR(f->gain_db, 20.0 * std::log10(2.0), 1e-9);
}

TEST(LibcameraStreaming, StopCancelsWithoutFailuresAndStartAgainCountsFromZero) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  const LibcameraStreamConfig s = rig.camera->configured();
  rig.camera->Deliver(Good(Payload(s, 0)));
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  const int completed_before = rig.camera->completed();
  ASSERT_TRUE(rig.backend->Stop().ok());
  EXPECT_EQ(rig.camera->completed(), completed_before + 4);  // the four pending, cancelled
  EXPECT_EQ(rig.backend->stats().failures, 0u);
  EXPECT_FALSE(rig.camera->started());
  EXPECT_EQ(rig.camera->allocated(), 0);       // buffers freed
  EXPECT_EQ(rig.camera->refused_queues(), 0);  // nothing requeued while stopping

  ASSERT_TRUE(rig.backend->Start().ok());
  rig.camera->Deliver(Good(Payload(s, 7)));
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->sequence, 0u);
  EXPECT_EQ(f->data[0], 7);
  EXPECT_TRUE(rig.backend->Close().ok());
  EXPECT_FALSE(rig.camera->acquired());
}

TEST(LibcameraStreaming, AReaderThatFallsBehindLosesTheOldestFrames) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8, 2));  // queue of two frames
  const LibcameraStreamConfig s = rig.camera->configured();
  for (int i = 0; i < 5; ++i) rig.camera->Deliver(Good(Payload(s, i)));
  ASSERT_TRUE(rig.camera->WaitDelivered(kFrameWaitMs));
  EXPECT_EQ(rig.backend->stats().dropped, 3u);
  Result<Frame> a = rig.backend->WaitFrame(kFrameWaitMs);
  Result<Frame> b = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->sequence, 3u);  // the newest two
  EXPECT_EQ(b->sequence, 4u);
}

// ---------------------------------------------------------------------------------------------
// Errors.

TEST(LibcameraErrors, FrameErrorAndShortPayloadsAreFailuresAndTheRequestIsRecycled) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  const LibcameraStreamConfig s = rig.camera->configured();
  Delivery broken = Good(std::vector<std::uint8_t>(s.frame_size_bytes, 0x99));
  broken.status = FrameStatus::kError;
  Delivery truncated = Good(Payload(s, 0));
  truncated.bytes_used = s.frame_size_bytes / 2;
  rig.camera->Deliver(broken);
  rig.camera->Deliver(truncated);
  for (int i = 0; i < 4; ++i) rig.camera->Deliver(Good(Payload(s, 10 + i)));  // needs recycling
  for (int i = 0; i < 4; ++i) {
    Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
    ASSERT_TRUE(f.ok()) << i << ": " << f.status().ToString();
    EXPECT_EQ(f->sequence, static_cast<std::uint64_t>(2 + i));
    EXPECT_EQ(f->data[0], 10 + i);
  }
  EXPECT_EQ(rig.backend->stats().failures, 2u);
  EXPECT_EQ(rig.backend->stats().completed, 4u);
}

TEST(LibcameraErrors, SequenceGapsCountAsUnderruns) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  const LibcameraStreamConfig s = rig.camera->configured();
  rig.camera->Deliver(Good(Payload(s, 0)));
  Delivery late = Good(Payload(s, 1));
  late.sequence_skip = 2;
  rig.camera->Deliver(late);
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->sequence, 3u);
  EXPECT_EQ(rig.backend->stats().underruns, 2u);
}

TEST(LibcameraErrors, CancelledRequestsAreFailuresAndAllCancelledIsAnIoError) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  const LibcameraStreamConfig s = rig.camera->configured();
  rig.camera->Deliver(Good(Payload(s, 0)));
  for (int i = 0; i < 4; ++i) {
    Delivery cancelled;
    cancelled.cancel_request = true;  // the pipeline gave up on them
    rig.camera->Deliver(cancelled);
  }
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  Result<Frame> f = rig.backend->WaitFrame(kFrameWaitMs);
  EXPECT_EQ(f.status().code(), ErrorCode::kIoError);
  EXPECT_NE(f.status().message().find("cancelled every request"), std::string::npos);
  EXPECT_EQ(rig.backend->stats().failures, 4u);
  EXPECT_EQ(rig.camera->queued(), 0);  // cancelled requests were not queued again
}

TEST(LibcameraErrors, NoFrameIsATimeout) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  const auto t0 = std::chrono::steady_clock::now();
  Result<Frame> f = rig.backend->WaitFrame(30);
  const auto waited = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(f.status().code(), ErrorCode::kTimeout);
  EXPECT_GE(waited, std::chrono::milliseconds(30));  // how soon it returns is not asserted
  EXPECT_EQ(rig.backend->stats().timeouts, 1u);
}

TEST(LibcameraErrors, CameraRemovedMidStreamIsDeviceLostWithoutHanging) {
  Rig rig = MakeRig();
  Stream(rig, Config(64, 32, PixelFormat::kMono8));
  rig.camera->Deliver(Good(Payload(rig.camera->configured(), 0)));
  ASSERT_TRUE(rig.backend->WaitFrame(kFrameWaitMs).ok());
  std::thread unplug([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    rig.camera->Disconnect();
  });
  const auto t0 = std::chrono::steady_clock::now();
  Result<Frame> lost = rig.backend->WaitFrame(kNeverMs);
  const auto waited = std::chrono::steady_clock::now() - t0;
  unplug.join();
  EXPECT_EQ(lost.status().code(), ErrorCode::kDeviceLost) << lost.status().ToString();
  EXPECT_NE(lost.status().message().find("was removed"), std::string::npos);
  EXPECT_LT(waited, std::chrono::milliseconds(kNeverMs / 2));  // woken by the removal
  EXPECT_EQ(rig.backend->state(), DeviceState::kClosed);
  EXPECT_FALSE(rig.camera->acquired());
  EXPECT_EQ(rig.camera->allocated(), 0);
}

TEST(LibcameraErrors, CameraRemovedWhileConfiguredFailsStart) {
  Rig rig = MakeRig();
  ASSERT_TRUE(rig.backend->Open().ok());
  ASSERT_TRUE(rig.backend->Configure(Config(64, 32, PixelFormat::kMono8)).ok());
  rig.camera->Disconnect();
  // The removal is reported on the double's thread; Start sees it or libcamera's -ENODEV.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(rig.backend->Start().code(), ErrorCode::kDeviceLost);
  EXPECT_TRUE(rig.backend->Close().ok());
}

}  // namespace
}  // namespace omnipolar::capture
