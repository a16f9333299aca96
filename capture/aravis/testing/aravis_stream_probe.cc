// aravis_stream_probe: streams from an aravis:// camera through AravisBackend for a while and
// prints one JSON object with what it measured. Used by bench/aravis_vs_arv_camera_test.py.
//
//   aravis_stream_probe [--uri aravis://127.0.0.1] [--seconds 5] [--fps 0] [--width 1024]
//                       [--height 1024] [--format Mono8] [--buffers 8] [--warmup 1]
//
// --fps 0 free-runs (as fast as the camera goes). The first --warmup seconds are not counted.
// Output fields: frames and frames_per_s over the measured window; completed, failures,
// underruns, dropped, missing_packets, resent_packets (the backend's stats() over the window);
// sequence_gaps (frames the camera numbered but that never arrived good); copies_per_frame (pixel
// copies made by omnipolar between the ArvBuffer and Frame::data: 0 when every frame was lent
// zero-copy) and aravis_copies_per_frame (Aravis' own copy from packets into the buffer: 1).
// The run_* fields count the whole stream, warm-up included (as a peer's end-of-run totals do).
// Exit code 0 on success, 1 with {"error": ...} when the camera cannot be opened or streamed.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

#include "capture/aravis/aravis_backend.h"

namespace {

using namespace omnipolar::capture;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string uri = "aravis://127.0.0.1";
  double seconds = 5.0;
  double fps = 0.0;
  int width = 1024;
  int height = 1024;
  std::string format = "Mono8";
  int buffers = 8;
  double warmup_s = 1.0;
};

[[noreturn]] void Usage(const std::string& why) {
  std::fprintf(stderr,
               "aravis_stream_probe: %s\nusage: aravis_stream_probe [--uri URI] [--seconds S] "
               "[--fps F] [--width W] [--height H] [--format F] [--buffers N] [--warmup S]\n",
               why.c_str());
  std::exit(2);
}

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) out += c;
  }
  return out + "\"";
}

int Fail(const std::string& what, const Status& s) {
  std::printf("{\"error\": %s}\n", Quote(what + ": " + s.ToString()).c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") Usage("help");
    if (i + 1 >= argc) Usage("missing value after " + arg);
    const std::string v = argv[++i];
    if (arg == "--uri")
      o.uri = v;
    else if (arg == "--seconds")
      o.seconds = std::atof(v.c_str());
    else if (arg == "--fps")
      o.fps = std::atof(v.c_str());
    else if (arg == "--width")
      o.width = std::atoi(v.c_str());
    else if (arg == "--height")
      o.height = std::atoi(v.c_str());
    else if (arg == "--format")
      o.format = v;
    else if (arg == "--buffers")
      o.buffers = std::atoi(v.c_str());
    else if (arg == "--warmup")
      o.warmup_s = std::atof(v.c_str());
    else
      Usage("unknown argument " + arg);
  }
  if (!(o.seconds > 0.0)) Usage("--seconds must be > 0");
  const std::optional<PixelFormat> format = ParsePixelFormat(o.format);
  if (!format) Usage("unknown --format " + o.format);

  Result<DeviceUri> uri = ParseDeviceUri(o.uri);
  if (!uri.ok()) return Fail("uri", uri.status());
  AravisBackend camera(uri.value());
  if (Status s = camera.Open(); !s.ok()) return Fail("open", s);
  CaptureConfig config;
  config.width = o.width;
  config.height = o.height;
  config.pixel_format = *format;
  config.frame_rate_hz = o.fps;
  config.buffer_count = o.buffers;
  Result<Negotiation> negotiation = camera.Configure(config);
  if (!negotiation.ok()) return Fail("configure", negotiation.status());
  if (Status s = camera.Start(); !s.ok()) return Fail("start", s);

  // Sequence gaps over the whole run (warm-up included), to compare with a peer's totals.
  std::optional<std::uint64_t> last_sequence;
  std::uint64_t run_frames = 0, run_gaps = 0;
  auto count = [&](const Frame& frame) {
    ++run_frames;
    if (last_sequence && frame.sequence > *last_sequence + 1) {
      run_gaps += frame.sequence - *last_sequence - 1;
    }
    last_sequence = frame.sequence;
  };
  const auto run_start = Clock::now();
  const auto warmup_end = run_start + std::chrono::duration<double>(o.warmup_s);
  while (Clock::now() < warmup_end) {
    Result<Frame> frame = camera.WaitFrame(1000);
    if (frame.ok()) {
      count(frame.value());
    } else if (frame.status().code() != ErrorCode::kTimeout) {
      return Fail("warm-up", frame.status());
    }
  }

  const StreamStats before = camera.stats();
  const std::uint64_t gaps_before = run_gaps;
  std::uint64_t frames = 0, copies = 0;
  const auto start = Clock::now();
  const auto end = start + std::chrono::duration<double>(o.seconds);
  while (Clock::now() < end) {
    Result<Frame> frame = camera.WaitFrame(1000);
    if (!frame.ok()) {
      if (frame.status().code() == ErrorCode::kTimeout) continue;
      return Fail("stream", frame.status());
    }
    ++frames;
    if (!camera.IsZeroCopy(frame.value())) ++copies;
    count(frame.value());
  }
  const double elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
  const double run_s = std::chrono::duration<double>(Clock::now() - run_start).count();
  const StreamStats after = camera.stats();
  camera.Close();

  const CaptureConfig& c = negotiation->config;
  std::printf(
      "{\"uri\": %s, \"width\": %d, \"height\": %d, \"pixel_format\": %s, \"fps_requested\": %g, "
      "\"seconds\": %.3f, \"frames\": %llu, \"frames_per_s\": %.2f, \"completed\": %llu, "
      "\"failures\": %llu, \"underruns\": %llu, \"dropped\": %llu, \"missing_packets\": %llu, "
      "\"resent_packets\": %llu, \"sequence_gaps\": %llu, \"copies_per_frame\": %.3f, "
      "\"aravis_copies_per_frame\": 1, \"socket_buffer_bytes\": %d, \"run_seconds\": %.3f, "
      "\"run_frames\": %llu, \"run_failures\": %llu, \"run_underruns\": %llu, "
      "\"run_missing_packets\": %llu, \"run_sequence_gaps\": %llu}\n",
      Quote(o.uri).c_str(), c.width, c.height,
      Quote(std::string(PixelFormatName(c.pixel_format))).c_str(), o.fps, elapsed_s,
      static_cast<unsigned long long>(frames), frames / elapsed_s,
      static_cast<unsigned long long>(after.completed - before.completed),
      static_cast<unsigned long long>(after.failures - before.failures),
      static_cast<unsigned long long>(after.underruns - before.underruns),
      static_cast<unsigned long long>(after.dropped - before.dropped),
      static_cast<unsigned long long>(after.missing_packets - before.missing_packets),
      static_cast<unsigned long long>(after.resent_packets - before.resent_packets),
      static_cast<unsigned long long>(run_gaps - gaps_before),
      frames > 0 ? static_cast<double>(copies) / frames : 0.0, AravisBackend::kSocketBufferBytes,
      run_s, static_cast<unsigned long long>(run_frames),
      static_cast<unsigned long long>(after.failures),
      static_cast<unsigned long long>(after.underruns),
      static_cast<unsigned long long>(after.missing_packets),
      static_cast<unsigned long long>(run_gaps));
  return 0;
}
