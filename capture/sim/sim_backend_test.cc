// sim:// through the Backend interface: URI parsing, negotiation, frame metadata and pacing,
// the software trigger, SetPose while streaming, determinism per seed, RGB8, exposure and gain,
// dropped-frame accounting.
#include "capture/sim/sim_backend.h"

#include <gtest/gtest.h>
#include <time.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"

namespace omnipolar::capture {
namespace {

constexpr int kTimeoutMs = 2000;  // generous: the machine is shared

std::int64_t NowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::unique_ptr<SimBackend> MakeSim(const std::string& uri_text) {
  Result<DeviceUri> uri = ParseDeviceUri(uri_text);
  EXPECT_TRUE(uri.ok()) << uri.status().ToString();
  Result<SimOptions> options = SimOptionsFromUri(uri.value());
  EXPECT_TRUE(options.ok()) << options.status().ToString();
  return std::make_unique<SimBackend>(uri_text, options.value());
}

std::unique_ptr<SimBackend> MakeSim(SimOptions options) {
  return std::make_unique<SimBackend>("sim://", std::move(options));
}

// Open, configure and start; fails the test on any error.
void StartStream(Backend& b, const CaptureConfig& config = {}) {
  ASSERT_TRUE(b.Open().ok());
  Result<Negotiation> n = b.Configure(config);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  ASSERT_TRUE(b.Start().ok());
}

Frame NextFrame(Backend& b) {
  Result<Frame> frame = b.WaitFrame(kTimeoutMs);
  EXPECT_TRUE(frame.ok()) << frame.status().ToString();
  return frame.ok() ? frame.value() : Frame{};
}

std::vector<std::uint8_t> Pixels(const Frame& f) {
  return f.buffer ? std::vector<std::uint8_t>(f.data, f.data + f.size_bytes())
                  : std::vector<std::uint8_t>{};
}

// What the sim camera should show at a pose, rendered directly (noise 0).
std::vector<std::uint8_t> Reference(SimOptions::Scene scene, std::uint64_t seed,
                                    const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  SceneRendererOptions o;
  o.noise_grey_levels = 0.0;
  SceneRenderer r(
      DefaultSimCamera(), 1024, 1024,
      std::make_shared<const Scene>(
          scene == SimOptions::Scene::kRoom ? SceneKind::kRoom : SceneKind::kCorridor, seed),
      o);
  std::vector<std::uint8_t> image(1024 * 1024);
  r.Render(R, t, image.data(), 1024, 0);
  return image;
}

TEST(SimBackend, ListsOneDevice) {
  const std::vector<DeviceInfo> devices = ListSimDevices();
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_EQ(devices[0].uri, "sim://");
  EXPECT_EQ(devices[0].backend, "sim");
  EXPECT_EQ(devices[0].model, "synthetic catadioptric camera");
}

TEST(SimBackend, ParsesItsUriParameters) {
  Result<SimOptions> defaults = SimOptionsFromUri(ParseDeviceUri("sim://").value());
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->scene, SimOptions::Scene::kRoom);
  EXPECT_EQ(defaults->noise_grey_levels, 2.0);
  EXPECT_EQ(defaults->seed, 0u);
  EXPECT_EQ(defaults->frame_rate_hz, 60.0);
  EXPECT_EQ(defaults->camera, nullptr);

  Result<SimOptions> o =
      SimOptionsFromUri(ParseDeviceUri("sim://?scene=corridor&noise=1.5&seed=7&fps=30").value());
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->scene, SimOptions::Scene::kCorridor);
  EXPECT_EQ(o->noise_grey_levels, 1.5);
  EXPECT_EQ(o->seed, 7u);
  EXPECT_EQ(o->frame_rate_hz, 30.0);
}

TEST(SimBackend, RefusesUnknownParametersNamingThemAndBadValues) {
  Result<std::unique_ptr<Backend>> b =
      CreateSimBackend(ParseDeviceUri("sim://?seed=1&colour=red&zoom=2").value());
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("colour"), std::string::npos) << b.status().message();
  EXPECT_NE(b.status().message().find("zoom"), std::string::npos) << b.status().message();
  for (const char* bad :
       {"sim://?scene=kitchen", "sim://?noise=-1", "sim://?noise=abc",
        "sim://?noise=", "sim://?seed=-3", "sim://?seed=1.5", "sim://?fps=5000", "sim://camera0"}) {
    Result<SimOptions> o = SimOptionsFromUri(ParseDeviceUri(bad).value());
    EXPECT_FALSE(o.ok()) << bad;
    EXPECT_EQ(o.status().code(), ErrorCode::kInvalidArgument) << bad;
  }
}

TEST(SimBackend, CreatesTheDefaultHyperbolicCamera) {
  Result<std::unique_ptr<Backend>> b = CreateSimBackend(ParseDeviceUri("sim://").value());
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b.value()->backend_name(), "sim");
  const auto* sim = dynamic_cast<SimBackend*>(b.value().get());
  ASSERT_NE(sim, nullptr);
  const Camera& cam = *sim->options().camera;
  EXPECT_EQ(cam.model(), ModelId::kHyperbolic);
  EXPECT_EQ(cam.mirror_params(), (std::vector<double>{28.1, 23.4}));
  EXPECT_EQ(cam.K()(0, 0), 1300.0);
  EXPECT_EQ(cam.K()(0, 2), 511.5);
  EXPECT_EQ(cam.rim_radius(), 30.0);
  EXPECT_EQ(b.value()->model(), "synthetic catadioptric camera (hyperbolic)");
}

TEST(SimBackend, NegotiatesSizeFormatRateExposureAndGain) {
  auto b = MakeSim("sim://?fps=30");
  ASSERT_TRUE(b->Open().ok());

  Result<Negotiation> defaults = b->Validate(CaptureConfig{});
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->validity, ConfigValidity::kValid);
  EXPECT_EQ(defaults->config.width, 1024);
  EXPECT_EQ(defaults->config.height, 1024);
  EXPECT_EQ(defaults->config.frame_rate_hz, 30.0) << "0 asks for the device's own rate";

  CaptureConfig wrong;
  wrong.width = 640;
  wrong.height = 480;
  wrong.offset_x = 10;
  wrong.frame_rate_hz = 60.0;
  wrong.exposure_us = 5.0;
  wrong.gain_db = 40.0;
  Result<Negotiation> adjusted = b->Validate(wrong);
  ASSERT_TRUE(adjusted.ok());
  EXPECT_EQ(adjusted->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(adjusted->config.width, 1024);
  EXPECT_EQ(adjusted->config.height, 1024);
  EXPECT_EQ(adjusted->config.offset_x, 0);
  EXPECT_EQ(adjusted->config.frame_rate_hz, 30.0);
  EXPECT_EQ(*adjusted->config.exposure_us, SimBackend::kMinExposureUs);
  EXPECT_EQ(*adjusted->config.gain_db, SimBackend::kMaxGainDb);
  ASSERT_EQ(adjusted->notes.size(), 5u);
  EXPECT_NE(adjusted->notes[0].find("640 x 480 -> 1024 x 1024"), std::string::npos)
      << adjusted->notes[0];

  CaptureConfig mono16;
  mono16.pixel_format = PixelFormat::kMono16;
  Result<Negotiation> invalid = b->Validate(mono16);
  ASSERT_TRUE(invalid.ok());
  EXPECT_EQ(invalid->validity, ConfigValidity::kInvalid);
  EXPECT_NE(invalid->notes.at(0).find("Mono16"), std::string::npos);
  Result<Negotiation> refused = b->Configure(mono16);
  EXPECT_EQ(refused.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(b->state(), DeviceState::kOpen) << "a refused configuration changes nothing";

  CaptureConfig rgb;
  rgb.pixel_format = PixelFormat::kRGB8;
  EXPECT_EQ(b->Validate(rgb)->validity, ConfigValidity::kValid);
}

TEST(SimBackend, FramesCarryTheirMetadataAndSequencesAccountForDrops) {
  auto b = MakeSim("sim://?seed=2");
  const std::int64_t before = NowNs();
  StartStream(*b);
  std::int64_t last_ts = 0;
  std::uint64_t last_seq = 0;
  for (int k = 0; k < 20; ++k) {
    const Frame f = NextFrame(*b);
    EXPECT_EQ(f.width, 1024);
    EXPECT_EQ(f.height, 1024);
    EXPECT_EQ(f.format, PixelFormat::kMono8);
    EXPECT_EQ(f.stride_bytes, 1024u);
    EXPECT_TRUE(f.complete);
    EXPECT_EQ(f.device_id, "sim://?seed=2");
    EXPECT_EQ(f.exposure_us, SimBackend::kReferenceExposureUs);
    EXPECT_EQ(f.gain_db, 0.0);
    if (k == 0) {
      EXPECT_EQ(f.sequence, 0u) << "sequences start at 0 each stream";
    } else {
      EXPECT_GT(f.sequence, last_seq);
      EXPECT_GT(f.timestamp_ns, last_ts);
    }
    EXPECT_GE(f.timestamp_ns, before);
    EXPECT_LE(f.timestamp_ns, NowNs());
    last_ts = f.timestamp_ns;
    last_seq = f.sequence;
  }
  ASSERT_TRUE(b->Stop().ok());
  // Free-running faster than we read: every gap in the sequence is a counted drop.
  const StreamStats stats = b->stats();
  EXPECT_EQ(stats.completed, 20u);
  // Every frame older than the last one read was either read or dropped (more may have been
  // dropped after it, before Stop), or its slot was missed while a loaded machine stalled the
  // renderer (an underrun: the sequence number is skipped, as a paced camera's would be).
  EXPECT_GE(stats.dropped + stats.underruns, last_seq + 1 - 20) << "last sequence " << last_seq;
}

// A paced stream keeps a fixed-rate camera's clock whatever the machine's load: frame k is
// stamped start + k / rate and never delivered before that; a slot missed in a stall is a
// counted gap. No assertion here depends on how fast the machine is.
TEST(SimBackend, PacedStreamsKeepTheCamerasClock) {
  constexpr double kRateHz = 50.0;
  constexpr double kPeriodNs = 1e9 / kRateHz;
  constexpr int kFrames = 25;
  auto b = MakeSim("sim://");
  CaptureConfig c;
  c.frame_rate_hz = kRateHz;
  StartStream(*b, c);
  std::vector<Frame> frames;
  for (int k = 0; k < kFrames; ++k) {
    frames.push_back(NextFrame(*b));
    EXPECT_GE(MonotonicNowNs(), frames.back().timestamp_ns) << "frame delivered before its slot";
  }
  for (int k = 1; k < kFrames; ++k) {
    ASSERT_GT(frames[k].sequence, frames[k - 1].sequence);
    const double slots = static_cast<double>(frames[k].sequence - frames[k - 1].sequence);
    // One nanosecond of rounding per slot time.
    EXPECT_NEAR(static_cast<double>(frames[k].timestamp_ns - frames[k - 1].timestamp_ns),
                slots * kPeriodNs, 2.0)
        << "frames " << frames[k - 1].sequence << " and " << frames[k].sequence;
  }
  ASSERT_TRUE(b->Stop().ok());
  // Every sequence number not read was a slot skipped in a stall or a frame the queue dropped.
  const StreamStats stats = b->stats();
  EXPECT_GE(stats.underruns + stats.dropped, frames.back().sequence + 1 - kFrames);
}

TEST(SimBackend, SoftwareTriggerRendersOneFramePerTriggerAndNoneWithout) {
  auto b = MakeSim("sim://");
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  StartStream(*b, c);
  Result<Frame> none = b->WaitFrame(150);
  EXPECT_EQ(none.status().code(), ErrorCode::kTimeout);
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(b->Trigger().ok());
  for (int k = 0; k < 3; ++k) EXPECT_EQ(NextFrame(*b).sequence, static_cast<std::uint64_t>(k));
  EXPECT_EQ(b->WaitFrame(150).status().code(), ErrorCode::kTimeout)
      << "three triggers, three frames";
  ASSERT_TRUE(b->Trigger().ok());
  EXPECT_EQ(NextFrame(*b).sequence, 3u);
  EXPECT_EQ(b->stats().timeouts, 2u);
}

TEST(SimBackend, TriggerIsRefusedInFreeRun) {
  auto b = MakeSim("sim://?fps=10");
  StartStream(*b);
  EXPECT_EQ(b->Trigger().code(), ErrorCode::kWrongState);
}

TEST(SimBackend, SetPoseWhileStreamingTakesEffectAtTheNextFrame) {
  SimOptions o;
  o.noise_grey_levels = 0.0;
  auto b = MakeSim(o);
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  StartStream(*b, c);
  ASSERT_TRUE(b->Trigger().ok());
  const Frame first = NextFrame(*b);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.1, 0.0, 1.0).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(500.0, -300.0, 200.0);
  ASSERT_TRUE(b->SetPose(R, t).ok());
  ASSERT_TRUE(b->Trigger().ok());
  const Frame second = NextFrame(*b);
  EXPECT_EQ(Pixels(first),
            Reference(o.scene, 0, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()));
  EXPECT_EQ(Pixels(second), Reference(o.scene, 0, R, t))
      << "the frame after SetPose shows the new pose";
  Eigen::Matrix3d R_seen;
  Eigen::Vector3d t_seen;
  ASSERT_TRUE(b->FramePose(second.sequence, &R_seen, &t_seen));
  EXPECT_EQ(R_seen, R);
  EXPECT_EQ(t_seen, t);
  ASSERT_TRUE(b->FramePose(first.sequence, &R_seen, &t_seen));
  EXPECT_EQ(t_seen, Eigen::Vector3d::Zero());
  EXPECT_FALSE(b->FramePose(99, &R_seen, &t_seen));
}

TEST(SimBackend, SetPoseFromAnotherThreadWhileFreeRunning) {
  SimOptions o;
  o.noise_grey_levels = 0.0;
  o.seed = 5;
  auto b = MakeSim(o);
  StartStream(*b);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(-800.0, 600.0, -300.0);
  std::thread mover([&] { EXPECT_TRUE(b->SetPose(R, t).ok()); });
  mover.join();
  // Frames rendered before the call may still be queued; the first one rendered after it
  // carries the new pose, and its pixels are that pose's.
  for (int k = 0; k < 40; ++k) {
    const Frame f = NextFrame(*b);
    Eigen::Matrix3d R_seen;
    Eigen::Vector3d t_seen;
    if (!b->FramePose(f.sequence, &R_seen, &t_seen) || t_seen != t) continue;
    EXPECT_EQ(Pixels(f), Reference(o.scene, o.seed, R, t));
    return;
  }
  ADD_FAILURE() << "no frame with the new pose in 40 frames";
}

TEST(SimBackend, SetPoseRefusesANonRotationOrACentreOutsideTheRoomAndKeepsThePose) {
  auto b = MakeSim("sim://");
  Eigen::Matrix3d scaled = 1.01 * Eigen::Matrix3d::Identity();
  EXPECT_EQ(b->SetPose(scaled, Eigen::Vector3d::Zero()).code(), ErrorCode::kInvalidArgument);
  Eigen::Matrix3d mirror = Eigen::Matrix3d::Identity();
  mirror(2, 2) = -1.0;
  EXPECT_EQ(b->SetPose(mirror, Eigen::Vector3d::Zero()).code(), ErrorCode::kInvalidArgument);
  const Status outside = b->SetPose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, -1500));
  EXPECT_EQ(outside.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(outside.message().find("inside the scene"), std::string::npos) << outside.message();
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  b->GetPose(&R, &t);
  EXPECT_EQ(R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(t, Eigen::Vector3d::Zero());
}

TEST(SimBackend, OpenRefusesBadOptionsAndStaysClosed) {
  SimOptions small;
  small.width = 0;
  SimOptions loud;
  loud.noise_grey_levels = 80.0;
  SimOptions outside;
  outside.t = Eigen::Vector3d(0.0, 0.0, 5000.0);
  for (const SimOptions& o : {small, loud, outside}) {
    auto b = MakeSim(o);
    EXPECT_EQ(b->Open().code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(b->state(), DeviceState::kClosed);
  }
}

TEST(SimBackend, TheSameSeedGivesTheSameFramesAndAnotherSeedOthers) {
  auto a = MakeSim("sim://?seed=3&noise=2");
  auto same = MakeSim("sim://?seed=3&noise=2");
  auto other = MakeSim("sim://?seed=4&noise=2");
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  std::vector<std::vector<std::uint8_t>> frames[3];
  int i = 0;
  for (SimBackend* b : {a.get(), same.get(), other.get()}) {
    StartStream(*b, c);
    for (int k = 0; k < 2; ++k) {
      ASSERT_TRUE(b->Trigger().ok());
      frames[i].push_back(Pixels(NextFrame(*b)));
    }
    ++i;
  }
  EXPECT_EQ(frames[0], frames[1]);
  EXPECT_NE(frames[0][0], frames[0][1]) << "the noise changes from frame to frame";
  std::size_t differ = 0;
  for (std::size_t k = 0; k < frames[0][0].size(); ++k)
    differ += std::abs(frames[0][0][k] - frames[2][0][k]) > 8;
  EXPECT_GT(differ, 200000u) << "another seed, another texture";
}

TEST(SimBackend, Rgb8ReplicatesTheGreyImage) {
  auto mono = MakeSim("sim://?seed=1");
  auto rgb = MakeSim("sim://?seed=1");
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  StartStream(*mono, c);
  c.pixel_format = PixelFormat::kRGB8;
  StartStream(*rgb, c);
  ASSERT_TRUE(mono->Trigger().ok());
  ASSERT_TRUE(rgb->Trigger().ok());
  const Frame g = NextFrame(*mono), f = NextFrame(*rgb);
  ASSERT_EQ(f.format, PixelFormat::kRGB8);
  ASSERT_EQ(f.stride_bytes, 3u * 1024);
  for (std::size_t k = 0; k < 1024u * 1024; ++k) {
    ASSERT_EQ(f.data[3 * k], g.data[k]);
    ASSERT_EQ(f.data[3 * k + 1], g.data[k]);
    ASSERT_EQ(f.data[3 * k + 2], g.data[k]);
  }
}

TEST(SimBackend, ExposureAndGainScaleBrightnessAndAreReported) {
  SimOptions o;
  o.noise_grey_levels = 0.0;
  auto b = MakeSim(o);
  ASSERT_TRUE(b->Open().ok());
  auto mean_at = [&](std::optional<double> exposure_us, std::optional<double> gain_db, Frame* out) {
    CaptureConfig c;
    c.trigger = TriggerMode::kSoftware;
    c.exposure_us = exposure_us;
    c.gain_db = gain_db;
    EXPECT_TRUE(b->Configure(c).ok());
    EXPECT_TRUE(b->Start().ok());
    EXPECT_TRUE(b->Trigger().ok());
    *out = NextFrame(*b);
    EXPECT_TRUE(b->Stop().ok());
    double sum = 0.0;
    for (std::size_t k = 0; k < out->size_bytes(); ++k) sum += out->data[k];
    return sum / out->size_bytes();
  };
  Frame f;
  const double reference = mean_at(std::nullopt, std::nullopt, &f);
  const double half = mean_at(5000.0, std::nullopt, &f);
  EXPECT_EQ(f.exposure_us, 5000.0);
  EXPECT_NEAR(half / reference, 0.5, 0.01);
  const double doubled = mean_at(5000.0, 20.0 * std::log10(4.0), &f);  // x0.5 x4
  EXPECT_NEAR(f.gain_db, 12.04, 0.01);
  EXPECT_GT(doubled / reference, 1.5) << "brighter, though bright walls saturate";
}

TEST(SimBackend, CountsFramesDroppedWhileTheReaderSleeps) {
  auto b = MakeSim("sim://");
  CaptureConfig c;
  c.buffer_count = 2;
  StartStream(*b, c);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Frame f = NextFrame(*b);
  EXPECT_GT(f.sequence, 2u);
  // Nothing was read before f: every older frame was dropped, and counted (or its slot missed
  // by a stalled renderer on a loaded machine: an underrun).
  const StreamStats stats = b->stats();
  EXPECT_GE(stats.dropped + stats.underruns, f.sequence);
}

TEST(SimBackend, RestartsItsSequenceAndReopensAfterClose) {
  auto b = MakeSim("sim://?fps=100");
  StartStream(*b);
  NextFrame(*b);
  NextFrame(*b);
  ASSERT_TRUE(b->Stop().ok());
  ASSERT_TRUE(b->Start().ok());
  EXPECT_EQ(NextFrame(*b).sequence, 0u);
  ASSERT_TRUE(b->Close().ok());
  EXPECT_EQ(b->state(), DeviceState::kClosed);
  StartStream(*b);
  EXPECT_EQ(NextFrame(*b).sequence, 0u);
}

TEST(SimBackend, RendersThroughAnotherCameraModel) {
  Eigen::Matrix3d K;
  K << 540.0, 0.0, 511.5, 0.0, 540.0, 511.5, 0.0, 0.0, 1.0;
  SimOptions o;
  o.camera = std::make_shared<EllipticCamera>(30.0, 20.0, K);
  auto b = MakeSim(o);
  EXPECT_EQ(b->model(), "synthetic catadioptric camera (elliptic)");
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  StartStream(*b, c);
  ASSERT_TRUE(b->Trigger().ok());
  const Frame f = NextFrame(*b);
  // The centre pixel shows the camera's reflection, the corners the housing.
  EXPECT_LT(f.data[512 * 1024 + 512], 40);
  EXPECT_LT(f.data[5 * 1024 + 5], 20);
}

}  // namespace
}  // namespace omnipolar::capture
