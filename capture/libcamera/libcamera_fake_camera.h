// TESTS ONLY. A double of a libcamera camera at the adapter boundary (libcamera_camera.h).
//
// It is a double because no camera that libcamera supports exists on the development and CI
// machines (the real CameraManager lists zero cameras there; libcamera_system_test.cc shows it).
// It behaves as libcamera 0.0.x does where the backend depends on it: validate() answers Valid,
// Adjusted (a format the stream does not offer replaced by its first, sizes stepped and clamped,
// buffer counts clamped) or Invalid (a role the camera has no stream for); acquire() is
// exclusive (-EBUSY); requests can be queued only between start() and stop() and only when the
// application owns them; completions and `disconnected` run on a thread of the double's own
// (as on libcamera's CameraManager thread), one at a time; stop() completes every pending
// request as cancelled before it returns.
//
// Frames are scripted: each Deliver()ed frame completes the oldest queued request. Threading:
// every method is thread-safe.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/libcamera/libcamera_camera.h"
#include "capture/libcamera/libcamera_formats.h"

namespace omnipolar::capture::testing {

class FakeLibcameraCamera : public std::enable_shared_from_this<FakeLibcameraCamera> {
 public:
  struct Settings {
    std::string id = "/base/soc/i2c0mux/i2c@1/fake477@1a";
    std::string model = "fake477";
    std::vector<std::uint32_t> formats = {kLibcameraBGR888, kLibcameraXRGB8888, kLibcameraR8};
    std::vector<std::uint32_t> raw_formats = {kLibcameraSRGGB8};  // empty: no raw stream
    int default_width = 640, default_height = 480;
    int min_size = 32, max_width = 4056, max_height = 3040;
    int width_step = 8, height_step = 2;
    std::uint32_t row_alignment = 64;  // stride padding
    int default_buffers = 4, max_buffers = 6;
    LibcameraControlLimits limits{LibcameraRange{10, 100'000}, LibcameraRange{1.0, 16.0},
                                  LibcameraRange{8'333, 1'000'000}};
    bool adjust_colour_space = false;  // validate() says Adjusted with nothing else changed
  };

  struct Delivery {
    std::vector<std::uint8_t> payload;      // copied into the request's buffer
    std::optional<std::size_t> bytes_used;  // default: the payload's size
    LibcameraCompletion::FrameStatus status = LibcameraCompletion::FrameStatus::kSuccess;
    bool cancel_request = false;  // complete it as Request::RequestCancelled
    std::uint32_t sequence_skip = 0;
    std::uint64_t timestamp_ns = 0;  // 0: CLOCK_MONOTONIC now
    std::optional<double> exposure_time_us;
    std::optional<double> analogue_gain;
  };

  FakeLibcameraCamera();
  explicit FakeLibcameraCamera(Settings settings);
  ~FakeLibcameraCamera();

  std::unique_ptr<LibcameraCamera> NewHandle();
  const Settings& settings() const { return settings_; }

  void Deliver(Delivery delivery);
  void Disconnect();

  // Observations.
  bool acquired() const;
  bool started() const;
  int allocated() const;       // buffers (= requests) allocated now
  int queued() const;          // requests the camera holds now
  int queue_calls() const;     // successful Queue() calls since construction
  int refused_queues() const;  // Queue() calls refused (not running, not owned)
  int completed() const;       // completions emitted (cancellations included)
  LibcameraStreamConfig configured() const;
  LibcameraStartControls start_controls() const;
  // Waits (bounded) until every Deliver()ed frame has completed; false on timeout.
  bool WaitDelivered(int timeout_ms) const;

  // The adapter calls (through the handles).
  LibcameraValidity Validate(LibcameraStreamConfig* config) const;
  int Acquire();
  void Release();
  int Configure(LibcameraStreamConfig* config);
  void SetCallbacks(LibcameraCallbacks callbacks);
  int AllocateBuffers();
  int Start(const LibcameraStartControls& controls);
  int Queue(std::uint64_t cookie);
  int Stop();
  void FreeBuffers();

 private:
  struct Buffer {
    std::vector<std::uint8_t> memory;
    bool queued = false;
  };
  void Run();
  void Emit(const LibcameraCompletion& c);

  const Settings settings_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::mutex callback_mutex_;  // held while a callback runs
  LibcameraCallbacks callbacks_;
  bool acquired_ = false, started_ = false, disconnected_ = false, shutdown_ = false;
  bool disconnect_pending_ = false;
  bool cancel_pending_ = false;
  bool emitting_ = false;  // a delivery's callback runs
  std::optional<LibcameraStreamConfig> configured_;
  LibcameraStartControls start_controls_;
  std::vector<Buffer> buffers_;
  std::deque<std::uint64_t> queue_;
  std::deque<Delivery> deliveries_;
  std::uint32_t next_sequence_ = 0;
  int queue_calls_ = 0, refused_queues_ = 0, completed_ = 0;
  std::thread worker_;
};

// A provider over fake cameras.
class FakeLibcameraProvider : public LibcameraProvider {
 public:
  std::vector<std::shared_ptr<FakeLibcameraCamera>> cameras;
  std::string reason = "no camera in the fake provider";
  Listing List() override;
  std::unique_ptr<LibcameraCamera> Get(const std::string& id) override;
};

}  // namespace omnipolar::capture::testing
