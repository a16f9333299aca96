// AravisBackend against real GigE Vision peers on 127.0.0.1, inside a network namespace the test
// binary makes for itself (testing/netns.h):
//   (a) Aravis' own arv-fake-gv-camera-0.8, whose Mono8 frames are a diagonal ramp
//       v(x, y) = (x + y + frame_id) mod 255, checked pixel by pixel;
//   (b) the project's omnipolar_gv_test_camera (testing/gv_test_camera.cc) streaming sim renders
//       (capture/sim's SceneRenderer, the paper's hyperbolic camera in the sim room, one pose per
//       frame id), checked pixel-exact against the same frame rendered here.
// Faults: a lossy link (the cameras' gvsp-lost-ratio, and tc netem where the kernel has it), the
// server killed mid-stream, the server restarted. Tests whose peer is missing are skipped with
// the reason. Every wait is bounded.
#include "capture/aravis/aravis_backend.h"

#include <dirent.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/aravis/background_release.h"
#include "capture/aravis/frame_id_unwrapper.h"
#include "capture/aravis/link_watchdog.h"
#include "capture/aravis/testing/netns.h"
#include "capture/aravis/testing/peer_process.h"
#include "capture/aravis/testing/test_pattern.h"

namespace omnipolar::capture {
namespace {

namespace peers = omnipolar::capture::testing;
using Clock = std::chrono::steady_clock;

constexpr int kGvcpPort = 3956;
constexpr int kPeerStartTimeoutMs = 3000;
// The project camera's sensor (its default) and the pattern it renders.
constexpr int kSensorSize = 1024;
// A bound on the wait for DeviceLost after the camera goes away (it comes in ~1-2 s: the time is
// printed, not asserted; this bound only ends a wait that would otherwise never end).
constexpr int kDeviceLostWaitMs = 30000;
// Releasing a dead camera takes Aravis ~11 s (its farewell commands time out one by one); a
// Close() shorter than this did not wait for that.
constexpr int kReleaseInAravisMs = 5000;

int ElapsedMs(Clock::time_point since) {
  return static_cast<int>(
      std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - since).count());
}

// The namespace is made once per process, before any test runs and before any thread exists.
class NetnsEnvironment : public ::testing::Environment {
 public:
  static std::string& Reason() {
    static std::string reason = "the network namespace environment did not run";
    return reason;
  }
  void SetUp() override {
    if (std::optional<std::string> why = peers::NetworkNamespace::Unavailable()) {
      Reason() = *why;
      return;
    }
    Result<std::unique_ptr<peers::NetworkNamespace>> ns = peers::NetworkNamespace::Enter();
    if (!ns.ok()) {
      Reason() = ns.status().ToString();
      return;
    }
    ns_ = std::move(ns.value());
    Reason().clear();
  }
  void TearDown() override { ns_.reset(); }

 private:
  std::unique_ptr<peers::NetworkNamespace> ns_;
};

[[maybe_unused]] ::testing::Environment* const kNetnsEnvironment =
    ::testing::AddGlobalTestEnvironment(new NetnsEnvironment);

enum class Peer { kAravisFakeCamera, kProjectCamera };

std::string PeerName(Peer peer) {
  return peer == Peer::kAravisFakeCamera ? "AravisFakeCamera" : "ProjectCamera";
}
std::string PeerExecutable(Peer peer) {
  return peer == Peer::kAravisFakeCamera ? OMNIPOLAR_ARV_FAKE_GV_CAMERA : OMNIPOLAR_GV_TEST_CAMERA;
}
std::string PeerDeviceId(Peer peer) {
  return peer == Peer::kAravisFakeCamera ? "Aravis-Fake-GV01" : "Aravis-Fake-OMNI01";
}

struct PeerOptions {
  double lost_ratio = 0.0;         // fraction of GVSP packets the camera does not send
  std::vector<std::string> extra;  // more arguments (project camera)
};

const peers::TestPattern& Pattern() {
  static const peers::TestPattern pattern(peers::PatternSource::kSimRoom, kSensorSize, kSensorSize);
  return pattern;
}

// Pixel-exact check of one frame against what the peer sent.
::testing::AssertionResult PixelsMatch(Peer peer, const Frame& frame, const CaptureConfig& config) {
  if (!frame.complete) return ::testing::AssertionFailure() << "frame marked incomplete";
  if (frame.width != config.width || frame.height != config.height ||
      frame.format != config.pixel_format) {
    return ::testing::AssertionFailure()
           << "frame is " << frame.width << "x" << frame.height << " "
           << PixelFormatName(frame.format) << ", configured " << config.width << "x"
           << config.height << " " << PixelFormatName(config.pixel_format);
  }
  const std::size_t row_bytes = static_cast<std::size_t>(frame.width) * BytesPerPixel(frame.format);
  std::size_t mismatches = 0;
  int first_x = -1, first_y = -1;
  if (peer == Peer::kAravisFakeCamera) {
    if (frame.format != PixelFormat::kMono8) {
      return ::testing::AssertionFailure() << "the ramp check covers Mono8 only";
    }
    const int p0 = frame.data[0];
    for (int y = 0; y < frame.height; ++y) {
      const std::uint8_t* row = frame.data + y * frame.stride_bytes;
      for (int x = 0; x < frame.width; ++x) {
        if (row[x] != (x + y + p0) % 255 && mismatches++ == 0) first_x = x, first_y = y;
      }
    }
  } else {
    const std::uint64_t id = peers::TestPattern::ReadStamp(frame.data);
    const std::vector<std::uint8_t> expected = Pattern().Render(
        id, config.offset_x, config.offset_y, frame.width, frame.height, frame.format);
    for (int y = 0; y < frame.height; ++y) {
      const std::uint8_t* row = frame.data + y * frame.stride_bytes;
      const std::uint8_t* want = expected.data() + y * row_bytes;
      for (std::size_t b = 0; b < row_bytes; ++b) {
        if (row[b] != want[b] && mismatches++ == 0) {
          first_x = static_cast<int>(b / BytesPerPixel(frame.format));
          first_y = y;
        }
      }
    }
  }
  if (mismatches == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << mismatches << " bytes differ from what the "
         << (peer == Peer::kAravisFakeCamera ? "fake camera" : "test camera") << " sent; first at ("
         << first_x << ", " << first_y << ")";
}

// The largest SO_RCVBUF among this process's UDP sockets.
int LargestUdpReceiveBufferBytes() {
  int largest = 0;
  DIR* fds = opendir("/proc/self/fd");
  if (fds == nullptr) return 0;
  while (dirent* entry = readdir(fds)) {
    const int fd = std::atoi(entry->d_name);
    int type = 0, size = 0;
    socklen_t type_bytes = sizeof(type), size_bytes = sizeof(size);
    if (fd <= 2 || getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &type_bytes) != 0 ||
        type != SOCK_DGRAM || getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, &size_bytes) != 0) {
      continue;
    }
    largest = std::max(largest, size);
  }
  closedir(fds);
  return largest;
}

class AravisPeerTest : public ::testing::TestWithParam<Peer> {
 protected:
  void SetUp() override {
    if (!NetnsEnvironment::Reason().empty()) {
      GTEST_SKIP() << "no private network namespace for the GigE Vision peers: "
                   << NetnsEnvironment::Reason();
    }
    if (!peers::FindExecutable(PeerExecutable(peer()))) {
      GTEST_SKIP() << "peer executable missing: '" << PeerExecutable(peer())
                   << "' (arv-fake-gv-camera-0.8 comes with the aravis-tools package)";
    }
    // The local renderer takes ~0.1 s to build: not while frames are queueing.
    if (peer() == Peer::kProjectCamera) Pattern();
  }
  void TearDown() override {
    camera_.reset();
    server_.reset();
  }

  Peer peer() const { return GetParam(); }

  void StartServer(const PeerOptions& options = {}) {
    ASSERT_TRUE(WaitPortFree()) << "UDP port 3956 is still taken by an earlier server";
    std::vector<std::string> argv = {PeerExecutable(peer())};
    if (peer() == Peer::kAravisFakeCamera) {
      argv.insert(argv.end(), {"-i", "127.0.0.1"});
      if (options.lost_ratio > 0) {  // -r counts packets per thousand
        argv.insert(argv.end(), {"-r", std::to_string(options.lost_ratio * 1000)});
      }
    } else {
      argv.insert(argv.end(),
                  {"--interface", "127.0.0.1", "--lost-ratio", std::to_string(options.lost_ratio)});
      argv.insert(argv.end(), options.extra.begin(), options.extra.end());
    }
    Result<peers::PeerProcess> started = peers::PeerProcess::Start(argv);
    ASSERT_TRUE(started.ok()) << started.status().ToString();
    server_.emplace(std::move(started.value()));
    if (peer() == Peer::kProjectCamera) {
      ASSERT_TRUE(server_->WaitForOutput("ready", kPeerStartTimeoutMs)) << server_->output();
    }
    ASSERT_TRUE(peers::WaitForUdpPort(kGvcpPort, kPeerStartTimeoutMs))
        << "the camera server did not bind GVCP port 3956: " << server_->output();
  }

  static bool WaitPortFree() {
    const auto start = Clock::now();
    while (peers::UdpPortBound(kGvcpPort)) {
      if (ElapsedMs(start) > kPeerStartTimeoutMs) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }

  AravisBackend& NewCamera(const std::string& uri = "aravis://127.0.0.1") {
    Result<DeviceUri> parsed = ParseDeviceUri(uri);
    EXPECT_TRUE(parsed.ok());
    camera_ = std::make_unique<AravisBackend>(parsed.value());
    return *camera_;
  }

  static CaptureConfig SmallConfig() {
    CaptureConfig c;
    c.width = 256;
    c.height = 192;
    c.offset_x = 64;
    c.offset_y = 32;
    c.frame_rate_hz = 100.0;
    return c;
  }

  void OpenAndStart(const CaptureConfig& config) {
    AravisBackend& camera = NewCamera();
    ASSERT_TRUE(camera.Open().ok());
    Result<Negotiation> n = camera.Configure(config);
    ASSERT_TRUE(n.ok()) << n.status().ToString();
    ASSERT_EQ(n->validity, ConfigValidity::kValid) << n->notes.front();
    ASSERT_TRUE(camera.Start().ok());
  }

  // Streams until the camera reports loss; returns the time from the kill to DeviceLost.
  void KillServerAndExpectDeviceLost(int* lost_after_ms) {
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(camera_->WaitFrame(1000).ok());
    const auto killed = Clock::now();
    server_->Signal(SIGKILL);
    ASSERT_TRUE(server_->WaitExit(1000));
    Status last = Status::Ok();
    while (ElapsedMs(killed) < kDeviceLostWaitMs) {
      Result<Frame> frame = camera_->WaitFrame(250);
      if (frame.ok() || frame.status().code() == ErrorCode::kTimeout) continue;  // in flight
      last = frame.status();
      break;
    }
    *lost_after_ms = ElapsedMs(killed);
    ASSERT_EQ(last.code(), ErrorCode::kDeviceLost) << last.ToString();
    EXPECT_EQ(camera_->state(), DeviceState::kClosed);
    EXPECT_EQ(camera_->WaitFrame(0).status().code(), ErrorCode::kWrongState);
  }

  std::optional<peers::PeerProcess> server_;
  std::unique_ptr<AravisBackend> camera_;
};

TEST_P(AravisPeerTest, DiscoversTheCamera) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  const auto start = Clock::now();
  std::vector<DeviceInfo> devices = ListAravisDevices();
  const int took_ms = ElapsedMs(start);
  bool found = false;
  for (const DeviceInfo& d : devices) {
    if (d.uri == "aravis://" + PeerDeviceId(peer())) {
      found = true;
      EXPECT_EQ(d.backend, "aravis");
      EXPECT_NE(d.model.find("127.0.0.1"), std::string::npos) << d.model;
    }
  }
  EXPECT_TRUE(found) << devices.size() << " devices listed, none is " << PeerDeviceId(peer());
  std::printf("[ listed   ] %zu devices in %d ms\n", devices.size(), took_ms);
}

TEST_P(AravisPeerTest, OpensByIpAndById) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  for (const std::string& uri :
       {std::string("aravis://127.0.0.1"), "aravis://" + PeerDeviceId(peer())}) {
    AravisBackend& camera = NewCamera(uri);
    Status opened = camera.Open();
    ASSERT_TRUE(opened.ok()) << uri << ": " << opened.ToString();
    EXPECT_EQ(camera.device_id(), PeerDeviceId(peer()));
    EXPECT_NE(camera.model().find("Aravis Fake"), std::string::npos) << camera.model();
    EXPECT_TRUE(camera.Close().ok());
  }
}

TEST_P(AravisPeerTest, StreamsFramesPixelExactWithCleanStats) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  const CaptureConfig config = SmallConfig();
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  constexpr int kFrames = 40;
  std::optional<std::uint64_t> last_sequence;
  std::uint64_t gaps = 0;
  std::int64_t last_timestamp_ns = 0;
  FrameIdUnwrapper stamps;  // project camera: sequence gaps must follow its frame ids
  std::optional<Frame> kept;
  for (int i = 0; i < kFrames; ++i) {
    Result<Frame> frame = camera_->WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << "frame " << i << ": " << frame.status().ToString();
    EXPECT_TRUE(PixelsMatch(peer(), frame.value(), camera_->config())) << "frame " << i;
    EXPECT_TRUE(camera_->IsZeroCopy(frame.value()));
    EXPECT_EQ(frame->device_id, PeerDeviceId(peer()));
    EXPECT_GT(frame->timestamp_ns, last_timestamp_ns);
    EXPECT_LT(std::abs(MonotonicNowNs() - frame->timestamp_ns), 1'000'000'000);
    if (last_sequence) gaps += frame->sequence - *last_sequence - 1;
    if (peer() == Peer::kProjectCamera) {
      EXPECT_EQ(stamps.Next(peers::TestPattern::ReadStamp(frame->data)), frame->sequence);
    }
    last_sequence = frame->sequence;
    last_timestamp_ns = frame->timestamp_ns;
    if (i == kFrames / 2) kept = frame.value();  // held across Close below
  }
  const StreamStats s = camera_->stats();
  EXPECT_EQ(s.completed, static_cast<std::uint64_t>(kFrames));
  // No frame lost on a clean link: a gap can only be a frame this reader was too slow for.
  EXPECT_EQ(gaps, s.dropped);
  EXPECT_EQ(s.failures, 0u);
  EXPECT_EQ(s.missing_packets, 0u);
  EXPECT_EQ(s.underruns, 0u);
  EXPECT_TRUE(camera_->Close().ok());
  // A frame outlives the backend: its buffer is the reader's until dropped.
  ASSERT_TRUE(kept);
  EXPECT_TRUE(PixelsMatch(peer(), *kept, config)) << "a kept frame changed after Close";
}

TEST_P(AravisPeerTest, TheStreamSocketIsSizedBeforeTheFirstFrame) {
  // Aravis sizes the stream socket only when a frame starts, so a 1 MiB first frame would meet
  // the kernel's 208 KiB default and, on a busy machine, lose packets. With a software trigger
  // no frame has started yet after Start(): the 4 MiB must already be there (stream_socket.h).
  ASSERT_NO_FATAL_FAILURE(StartServer());
  CaptureConfig config;
  config.width = 1024;
  config.height = 1024;
  config.trigger = TriggerMode::kSoftware;
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  for (int cycle = 0; cycle < 3; ++cycle) {
    if (cycle > 0) {
      ASSERT_TRUE(camera_->Start().ok());
    }
    // The kernel reports twice the size asked for (its bookkeeping share).
    EXPECT_GE(LargestUdpReceiveBufferBytes(), 2 * AravisBackend::kSocketBufferBytes)
        << "cycle " << cycle;
    ASSERT_TRUE(camera_->Trigger().ok());
    Result<Frame> frame = camera_->WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_TRUE(PixelsMatch(peer(), frame.value(), config));
    ASSERT_TRUE(camera_->Stop().ok());
  }
  EXPECT_EQ(camera_->stats().failures, 0u);
  EXPECT_EQ(camera_->stats().missing_packets, 0u);
}

TEST_P(AravisPeerTest, SoftwareTriggerSendsOneFramePerTrigger) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  CaptureConfig config = SmallConfig();
  config.trigger = TriggerMode::kSoftware;
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  EXPECT_EQ(camera_->WaitFrame(300).status().code(), ErrorCode::kTimeout)
      << "a frame without a trigger";
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(camera_->Trigger().ok());
    Result<Frame> frame = camera_->WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << "trigger " << i << ": " << frame.status().ToString();
    EXPECT_TRUE(PixelsMatch(peer(), frame.value(), camera_->config()));
  }
  // A camera that waits for its trigger sends nothing, yet is not lost: the control channel
  // answers (LinkWatchdog's silence limit is 1.5 s).
  Result<Frame> quiet = camera_->WaitFrame(1800);
  EXPECT_EQ(quiet.status().code(), ErrorCode::kTimeout) << quiet.status().ToString();
  EXPECT_EQ(camera_->state(), DeviceState::kStreaming);
  EXPECT_EQ(camera_->stats().completed, 3u);
}

TEST_P(AravisPeerTest, LossyLinkCountsFailuresAndDeliversOnlyCompleteFrames) {
  // 1 % of the stream packets are never sent (and never resent): about one frame in three of
  // 256 x 192 (36 packets) loses at least one.
  ASSERT_NO_FATAL_FAILURE(StartServer({.lost_ratio = 0.01, .extra = {}}));
  const CaptureConfig config = SmallConfig();
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  int delivered = 0;
  std::uint64_t gaps = 0;
  std::uint64_t next_sequence = 0;  // sequences start at 0: a failed first frame is a gap too
  auto take_frame = [&]() -> std::optional<Frame> {
    Result<Frame> frame = camera_->WaitFrame(1000);
    EXPECT_TRUE(frame.ok()) << frame.status().ToString();
    if (!frame.ok()) return std::nullopt;
    ++delivered;
    EXPECT_TRUE(PixelsMatch(peer(), frame.value(), config)) << "an incomplete frame was delivered";
    gaps += frame->sequence - next_sequence;
    next_sequence = frame->sequence + 1;
    return std::move(frame.value());
  };
  const auto start = Clock::now();
  while (ElapsedMs(start) < 1500) ASSERT_TRUE(take_frame());
  // Failures are counted when Aravis gives a buffer up, so every failure in this snapshot
  // belongs to a frame whose leader came before it. Reading on until a frame that began after
  // the snapshot puts each of those failed frames between two delivered ones, as a gap.
  const std::int64_t snapshot_ns = MonotonicNowNs();
  const StreamStats s = camera_->stats();
  const std::uint64_t gaps_before = gaps;
  for (;;) {
    std::optional<Frame> frame = take_frame();
    ASSERT_TRUE(frame);
    if (frame->timestamp_ns > snapshot_ns + 1'000'000) break;
  }
  EXPECT_GT(delivered, 20);
  EXPECT_GT(s.failures, 0u);
  EXPECT_GT(s.missing_packets, 0u);
  EXPECT_GT(gaps_before, 0u) << "failed frames leave gaps in the sequence";
  // A frame whose every packet was lost is a gap with no failure, hence >=.
  EXPECT_GE(gaps, s.failures) << "gaps " << gaps << ", failures " << s.failures;
  std::printf("[ lossy    ] %d frames delivered, %llu failures, %llu missing packets, %llu gaps\n",
              delivered, static_cast<unsigned long long>(s.failures),
              static_cast<unsigned long long>(s.missing_packets),
              static_cast<unsigned long long>(gaps));
}

TEST_P(AravisPeerTest, KilledServerIsDeviceLost) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(SmallConfig()));
  int lost_after_ms = 0;
  ASSERT_NO_FATAL_FAILURE(KillServerAndExpectDeviceLost(&lost_after_ms));
  std::printf("[ lost     ] DeviceLost %d ms after the server was killed\n", lost_after_ms);
  const auto closing = Clock::now();
  EXPECT_TRUE(camera_->Close().ok());
  camera_.reset();
  EXPECT_LT(ElapsedMs(closing), kReleaseInAravisMs) << "closing a lost camera must not wait for it";
}

TEST_P(AravisPeerTest, RestartedServerIsReopenedAndStreamsAgain) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  const CaptureConfig config = SmallConfig();
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  int lost_after_ms = 0;
  ASSERT_NO_FATAL_FAILURE(KillServerAndExpectDeviceLost(&lost_after_ms));
  ASSERT_NO_FATAL_FAILURE(StartServer());
  // The same backend object opens again once the camera is back.
  Status opened = camera_->Open();
  ASSERT_TRUE(opened.ok()) << opened.ToString();
  ASSERT_TRUE(camera_->Configure(config).ok());
  ASSERT_TRUE(camera_->Start().ok());
  for (int i = 0; i < 10; ++i) {
    Result<Frame> frame = camera_->WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << "frame " << i << " after the restart: " << frame.status().ToString();
    EXPECT_TRUE(PixelsMatch(peer(), frame.value(), config));
    if (i == 0) {
      EXPECT_EQ(frame->sequence, 0u) << "a new stream counts from 0";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Peers, AravisPeerTest,
                         ::testing::Values(Peer::kAravisFakeCamera, Peer::kProjectCamera),
                         [](const ::testing::TestParamInfo<Peer>& info) {
                           return PeerName(info.param);
                         });

// Tests that need the project camera's options (increments, a restricted format list, a
// pattern for every format): the same fixture, one parameter.
class ProjectCameraFixture : public AravisPeerTest {};
INSTANTIATE_TEST_SUITE_P(Project, ProjectCameraFixture, ::testing::Values(Peer::kProjectCamera),
                         [](const ::testing::TestParamInfo<Peer>& info) {
                           return PeerName(info.param);
                         });

TEST_P(ProjectCameraFixture, NegotiatesTheRegionToIncrementsAndRejectsUnofferedFormats) {
  ASSERT_NO_FATAL_FAILURE(
      StartServer({.extra = {"--increment", "8", "--formats", "Mono8,Mono16"}}));
  AravisBackend& camera = NewCamera();
  ASSERT_TRUE(camera.Open().ok());
  CaptureConfig request;
  request.width = 650;      // -> 648 (increment 8)
  request.height = 333;     // -> 328
  request.offset_x = 1000;  // -> 1024 - 648 = 376
  request.offset_y = 5;     // -> 0
  request.frame_rate_hz = 50.0;
  Result<Negotiation> n = camera.Configure(request);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n->notes.size(), 4u);
  EXPECT_EQ(camera.config().width, 648);
  EXPECT_EQ(camera.config().height, 328);
  EXPECT_EQ(camera.config().offset_x, 376);
  EXPECT_EQ(camera.config().offset_y, 0);

  CaptureConfig rgb = request;
  rgb.pixel_format = PixelFormat::kRGB8;
  Result<Negotiation> invalid = camera.Validate(rgb);
  ASSERT_TRUE(invalid.ok());
  EXPECT_EQ(invalid->validity, ConfigValidity::kInvalid);
  std::string notes;
  for (const std::string& note : invalid->notes) notes += note + "\n";
  EXPECT_NE(notes.find("RGB8 is not offered by this camera; it offers Mono8, Mono16"),
            std::string::npos)
      << notes;
  Result<Negotiation> refused = camera.Configure(rgb);
  EXPECT_EQ(refused.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(camera.config().pixel_format, PixelFormat::kMono8)
      << "an invalid request changes nothing";

  // The adjusted region is what arrives: a pixel-exact crop of the sensor.
  ASSERT_TRUE(camera.Start().ok());
  for (int i = 0; i < 3; ++i) {
    Result<Frame> frame = camera.WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_TRUE(PixelsMatch(Peer::kProjectCamera, frame.value(), camera.config()));
  }
}

TEST_P(ProjectCameraFixture, AppliesFrameRateExposureAndGain) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  AravisBackend& camera = NewCamera();
  ASSERT_TRUE(camera.Open().ok());
  CaptureConfig c = SmallConfig();
  c.frame_rate_hz = 2000.0;  // the fake camera's range is 0.1 .. 1000 Hz
  c.exposure_us = 1e9;       // 10 .. 1e7 us
  c.gain_db = 3.0;
  Result<Negotiation> clamped = camera.Validate(c);
  ASSERT_TRUE(clamped.ok());
  EXPECT_EQ(clamped->validity, ConfigValidity::kAdjusted);
  EXPECT_DOUBLE_EQ(clamped->config.frame_rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(*clamped->config.exposure_us, 1e7);

  c.frame_rate_hz = 50.0;
  c.exposure_us = 5000.0;
  Result<Negotiation> n = camera.Configure(c);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->validity, ConfigValidity::kValid);
  // The rate the device holds, read back: the configuration's effect, not a timing.
  Result<double> rate = camera.DeviceFrameRateHz();
  ASSERT_TRUE(rate.ok()) << rate.status().ToString();
  EXPECT_NEAR(rate.value(), 50.0, 1e-6);
  ASSERT_TRUE(camera.Start().ok());
  std::optional<Frame> previous;
  std::vector<double> periods_ms;
  for (int i = 0; i < 16; ++i) {
    Result<Frame> frame = camera.WaitFrame(1000);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_DOUBLE_EQ(frame->exposure_us, 5000.0);
    EXPECT_DOUBLE_EQ(frame->gain_db, 3.0);
    if (previous && frame->sequence > previous->sequence) {
      periods_ms.push_back((frame->timestamp_ns - previous->timestamp_ns) /
                           static_cast<double>(frame->sequence - previous->sequence) / 1e6);
    }
    previous = frame.value();
  }
  // Host timestamps carry the receiver's and the peer's scheduling (a loaded machine delays
  // frames by tens of ms), so the interval they show is printed, never asserted.
  ASSERT_GE(periods_ms.size(), 10u);
  std::nth_element(periods_ms.begin(), periods_ms.begin() + periods_ms.size() / 2,
                   periods_ms.end());
  std::printf("[ figure ] at 50 Hz the median host-timestamp interval was %.2f ms\n",
              periods_ms[periods_ms.size() / 2]);
}

TEST_P(ProjectCameraFixture, StreamsEveryPixelFormatPixelExact) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  AravisBackend& camera = NewCamera();
  ASSERT_TRUE(camera.Open().ok());
  for (PixelFormat format :
       {PixelFormat::kMono16, PixelFormat::kRGB8, PixelFormat::kBayerRG8, PixelFormat::kMono8}) {
    CaptureConfig c = SmallConfig();
    c.pixel_format = format;
    c.offset_x = 333;  // odd: the Bayer phase follows the sensor position
    c.offset_y = 101;
    ASSERT_TRUE(camera.Configure(c).ok()) << PixelFormatName(format);
    ASSERT_TRUE(camera.Start().ok());
    for (int i = 0; i < 3; ++i) {
      Result<Frame> frame = camera.WaitFrame(1000);
      ASSERT_TRUE(frame.ok()) << PixelFormatName(format) << ": " << frame.status().ToString();
      EXPECT_EQ(frame->stride_bytes, static_cast<std::size_t>(c.width) * BytesPerPixel(format));
      EXPECT_TRUE(PixelsMatch(Peer::kProjectCamera, frame.value(), c)) << PixelFormatName(format);
    }
    ASSERT_TRUE(camera.Stop().ok());
  }
}

TEST_P(ProjectCameraFixture, AReaderThatFallsBehindGetsTheNewestFrames) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  CaptureConfig c = SmallConfig();
  c.buffer_count = 3;
  c.frame_rate_hz = 200.0;
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(c));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  Result<Frame> frame = camera_->WaitFrame(1000);
  ASSERT_TRUE(frame.ok());
  EXPECT_TRUE(PixelsMatch(Peer::kProjectCamera, frame.value(), c));
  EXPECT_LT(MonotonicNowNs() - frame->timestamp_ns, 200'000'000) << "a stale frame was kept";
  const StreamStats s = camera_->stats();
  EXPECT_GT(s.dropped, 0u);
  EXPECT_EQ(s.failures, 0u);
  // The dropped frames' buffers went back to the camera: it keeps streaming.
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(camera_->WaitFrame(1000).ok());
}

TEST_P(ProjectCameraFixture, ALostCameraIsReleasedInTheBackgroundInBoundedTime) {
  // DeviceLost and Close return at once; Aravis' farewell to the dead camera (GVCP commands
  // that time out one after the other) runs on a background thread and must end.
  ASSERT_NO_FATAL_FAILURE(StartServer());
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(SmallConfig()));
  int lost_after_ms = 0;
  ASSERT_NO_FATAL_FAILURE(KillServerAndExpectDeviceLost(&lost_after_ms));
  camera_.reset();
  EXPECT_GT(PendingBackgroundReleases(), 0);
  const auto start = Clock::now();
  EXPECT_TRUE(WaitForBackgroundReleases(std::chrono::seconds(20)));
  std::printf(
      "[ release  ] the lost camera's Aravis objects were released %d ms after "
      "DeviceLost\n",
      ElapsedMs(start));
}

TEST_P(ProjectCameraFixture, LossyLoopbackThroughNetemCountsFailures) {
  const std::optional<std::string> tc = peers::FindExecutable("tc");
  if (!tc) GTEST_SKIP() << "needs the `tc` tool (iproute2) for a netem qdisc";
  peers::CommandResult added =
      peers::RunCommand({*tc, "qdisc", "add", "dev", "lo", "root", "netem", "loss", "2%"});
  if (added.exit_code != 0) {
    GTEST_SKIP() << "tc netem is not available on this kernel (sch_netem): " << added.output;
  }
  // The namespace outlives this test (one per process): take the loss away whatever happens.
  struct RemoveQdisc {
    std::string tc;
    ~RemoveQdisc() { peers::RunCommand({tc, "qdisc", "del", "dev", "lo", "root"}); }
  } remove_qdisc{*tc};
  ASSERT_NO_FATAL_FAILURE(StartServer());
  const CaptureConfig config = SmallConfig();
  ASSERT_NO_FATAL_FAILURE(OpenAndStart(config));
  const auto start = Clock::now();
  int delivered = 0;
  while (ElapsedMs(start) < 1500) {
    Result<Frame> frame = camera_->WaitFrame(1000);
    if (!frame.ok()) continue;
    ++delivered;
    ASSERT_TRUE(PixelsMatch(Peer::kProjectCamera, frame.value(), config));
  }
  EXPECT_GT(delivered, 0);
  EXPECT_GT(camera_->stats().failures, 0u);
}

TEST(AravisBackend, OpeningAnAbsentCameraIsNotFoundInBoundedTime) {
  if (!NetnsEnvironment::Reason().empty()) {
    GTEST_SKIP() << "no private network namespace: " << NetnsEnvironment::Reason();
  }
  ASSERT_FALSE(peers::UdpPortBound(kGvcpPort)) << "a camera server is running";
  for (const char* uri : {"aravis://127.0.0.1", "aravis://Nobody-Absent-0000"}) {
    AravisBackend camera(ParseDeviceUri(uri).value());
    const auto start = Clock::now();
    Status s = camera.Open();
    EXPECT_EQ(s.code(), ErrorCode::kNotFound) << uri << ": " << s.ToString();
    // Bounded: the search gives up (in ~1 s here; printed, not asserted) instead of waiting on.
    EXPECT_LT(ElapsedMs(start), kDeviceLostWaitMs) << uri;
    std::printf("[ absent   ] %s: NotFound after %d ms\n", uri, ElapsedMs(start));
    EXPECT_EQ(camera.state(), DeviceState::kClosed);
  }
}

TEST(AravisBackend, UriWithParametersIsRefused) {
  Result<std::unique_ptr<Backend>> b =
      CreateAravisBackend(ParseDeviceUri("aravis://127.0.0.1?x=1").value());
  EXPECT_EQ(b.status().code(), ErrorCode::kInvalidArgument);
  Result<std::unique_ptr<Backend>> ok =
      CreateAravisBackend(ParseDeviceUri("aravis://127.0.0.1").value());
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok.value()->backend_name(), "aravis");
  EXPECT_EQ(ok.value()->state(), DeviceState::kClosed);
}

}  // namespace
}  // namespace omnipolar::capture
