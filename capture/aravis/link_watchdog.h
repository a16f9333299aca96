// Decides when a streaming camera has gone away. The camera is alive while anything comes back
// from it: a frame (good or failed) on the stream, or an answer on the control channel (the
// backend reads a register when the stream has been quiet for kProbeAfterQuietNs, so a camera
// waiting for a software trigger, or running at 1 frame/s, stays alive). It is lost when
//   - Aravis reports the control channel lost (its heartbeat thread's "control-lost" signal,
//     which by itself takes ~5 s: Aravis retries the heartbeat read for 5 s), or
//   - nothing came back for more than kSilenceLimitNs (1.5 s), which keeps DeviceLost within 2 s
//     of the camera's last sign of life.
//
// Times are CLOCK_MONOTONIC nanoseconds passed in by the caller, so the rules are testable with
// a fake clock. Threading: every method is safe to call from any thread (atomics only).
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>

#include "capture/frame.h"  // MonotonicNowNs

namespace omnipolar::capture {

class LinkWatchdog {
 public:
  static constexpr std::int64_t kSilenceLimitNs = 1'500'000'000;
  static constexpr std::int64_t kProbeAfterQuietNs = 200'000'000;

  // Streaming starts now: it counts as a sign of life, and clears a previous verdict.
  void Start(std::int64_t now_ns);
  void NoteFrame(std::int64_t now_ns);
  void NoteControlAnswer(std::int64_t now_ns);
  void NoteControlLost();  // Aravis' control-lost signal
  // A control command timed out on the owner thread (Aravis already retried it for 2.5 s).
  void NoteUnresponsive();

  // Nanoseconds since the last sign of life.
  std::int64_t QuietFor(std::int64_t now_ns) const;
  bool ShouldProbe(std::int64_t now_ns) const { return QuietFor(now_ns) >= kProbeAfterQuietNs; }
  // The reason when the camera counts as lost, nothing while it is alive.
  std::optional<std::string> Verdict(std::int64_t now_ns) const;
  // True once lost, control lost or unresponsive: the device's objects must then be released
  // without waiting for it (see background_release.h).
  bool unresponsive() const;

 private:
  std::atomic<std::int64_t> last_frame_ns_{0};
  std::atomic<std::int64_t> last_answer_ns_{0};
  std::atomic<bool> control_lost_{false};
  std::atomic<bool> unresponsive_{false};
  mutable std::atomic<bool> silent_{false};
};

}  // namespace omnipolar::capture
