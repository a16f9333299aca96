#include "capture/aravis/stream_session.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <optional>
#include <utility>

#include "capture/aravis/arv_pixel_format.h"

namespace omnipolar::capture {
namespace {

// How long the pump thread waits for a finished buffer before it looks at the watchdog again.
constexpr guint64 kPopTimeoutUs = 50'000;
// How often the prober thread wakes to see whether the stream has gone quiet.
constexpr auto kProbePeriod = std::chrono::milliseconds(100);
// Registers read as a sign of life. GigE Vision bootstrap register "Control Channel Privilege"
// (the one Aravis' own heartbeat reads); USB3 Vision ABRM "GenCP Version" at address 0.
constexpr guint64 kGvProbeAddress = 0x0A00;
constexpr guint64 kUvProbeAddress = 0x0000;

// Aravis' system timestamp is the host's CLOCK_REALTIME (ns) when the frame's leader arrived.
std::int64_t SystemToMonotonicNs(guint64 system_ns) {
  timespec real{}, mono{};
  clock_gettime(CLOCK_REALTIME, &real);
  clock_gettime(CLOCK_MONOTONIC, &mono);
  constexpr std::int64_t kNsPerS = 1'000'000'000;
  const std::int64_t mono_ns = static_cast<std::int64_t>(mono.tv_sec) * kNsPerS + mono.tv_nsec;
  if (system_ns == 0) return mono_ns;
  const std::int64_t real_ns = static_cast<std::int64_t>(real.tv_sec) * kNsPerS + real.tv_nsec;
  return mono_ns - (real_ns - static_cast<std::int64_t>(system_ns));
}

}  // namespace

void StreamSession::RequestStop() {
  {
    std::lock_guard lock(probe_mutex);
    stop.store(true);
  }
  probe_wake.notify_all();
}

void StreamSession::PumpLoop() {
  while (!stop.load()) {
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream.get(), kPopTimeoutUs);
    const std::int64_t now_ns = MonotonicNowNs();
    if (buffer != nullptr) {
      watchdog->NoteFrame(now_ns);
      Deliver(buffer);
    }
    if (std::optional<std::string> why = watchdog->Verdict(now_ns)) {
      queue->Fail(Status(ErrorCode::kDeviceLost, "aravis: " + *why));
      return;
    }
  }
}

void StreamSession::Reject(ArvBuffer* buffer) {
  const guint64 id = arv_buffer_get_frame_id(buffer);
  // The stream's first frame, even failed, is sequence 0: a failed first frame is a gap.
  // Later failed ids are not fed (they can arrive out of order, which would rebase).
  if (!unwrapper.started()) unwrapper.Next(id);
  if (std::find(recent_failed_ids.begin(), recent_failed_ids.end(), id + 1) ==
      recent_failed_ids.end()) {
    failures.fetch_add(1);
    recent_failed_ids[recent_failed_next] = id + 1;  // +1: 0 marks an empty entry
    recent_failed_next = (recent_failed_next + 1) % recent_failed_ids.size();
  }
  pool->Recycle(buffer);
}

void StreamSession::Deliver(ArvBuffer* buffer) {
  if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS ||
      arv_buffer_get_payload_type(buffer) != ARV_BUFFER_PAYLOAD_TYPE_IMAGE) {
    Reject(buffer);
    return;
  }
  const std::optional<PixelFormat> format =
      FromArvPixelFormat(arv_buffer_get_image_pixel_format(buffer));
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  gint x_padding = 0, y_padding = 0;
  arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
  size_t size = 0;
  const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(buffer, &size));
  if (!format || width <= 0 || height <= 0 || data == nullptr || x_padding < 0) {
    Reject(buffer);
    return;
  }
  const std::size_t row_bytes = static_cast<std::size_t>(width) * BytesPerPixel(*format);
  const std::size_t stride = row_bytes + static_cast<std::size_t>(x_padding);
  if (size < stride * static_cast<std::size_t>(height - 1) + row_bytes) {
    Reject(buffer);
    return;
  }
  const guint64 frame_id = arv_buffer_get_frame_id(buffer);
  const guint64 system_ns = arv_buffer_get_system_timestamp(buffer);
  Frame frame = pool->Lend(buffer, width, height, *format, stride, data);
  frame.timestamp_ns = SystemToMonotonicNs(system_ns);
  frame.sequence = unwrapper.Next(frame_id);
  frame.device_id = metadata.device_id;
  frame.complete = true;
  frame.exposure_us = metadata.exposure_us;
  frame.gain_db = metadata.gain_db;
  queue->Push(std::move(frame));
}

void StreamSession::ProbeLoop() {
  const guint64 address = is_gv ? kGvProbeAddress : kUvProbeAddress;
  std::unique_lock lock(probe_mutex);
  while (!stop.load()) {
    probe_wake.wait_for(lock, kProbePeriod, [&] { return stop.load(); });
    if (stop.load()) break;
    if (!watchdog->ShouldProbe(MonotonicNowNs())) continue;
    lock.unlock();
    guint32 value = 0;
    GErrorSlot error;
    // Blocks up to Aravis' GVCP timeout (5 x 500 ms) when the camera is gone.
    if (arv_device_read_register(device.get(), address, &value, error.out())) {
      watchdog->NoteControlAnswer(MonotonicNowNs());
    }
    lock.lock();
  }
}

StreamStats StreamSession::Stats() const {
  StreamStats s;
  guint64 completed = 0, aravis_failures = 0, underruns = 0;
  arv_stream_get_statistics(stream.get(), &completed, &aravis_failures, &underruns);
  s.underruns = underruns;
  if (is_gv) {
    guint64 resent = 0, missing = 0;
    arv_gv_stream_get_statistics(ARV_GV_STREAM(stream.get()), &resent, &missing);
    s.resent_packets = resent;
    s.missing_packets = missing;
  }
  s.failures = failures.load();
  s.dropped = queue->dropped();
  return s;
}

void StreamSession::Release() {
  if (pump.joinable()) pump.join();
  if (prober.joinable()) prober.join();
  pool->Detach();
  queue->Clear();
  stream.reset();  // the stream stops writing into the pool's memory here
  pool.reset();
  device.reset();
}

}  // namespace omnipolar::capture
