#include "capture/aravis/link_watchdog.h"

#include <time.h>

#include <algorithm>

namespace omnipolar::capture {

void LinkWatchdog::Start(std::int64_t now_ns) {
  last_frame_ns_.store(now_ns);
  last_answer_ns_.store(now_ns);
  control_lost_.store(false);
  unresponsive_.store(false);
  silent_.store(false);
}

void LinkWatchdog::NoteFrame(std::int64_t now_ns) { last_frame_ns_.store(now_ns); }
void LinkWatchdog::NoteControlAnswer(std::int64_t now_ns) { last_answer_ns_.store(now_ns); }
void LinkWatchdog::NoteControlLost() { control_lost_.store(true); }
void LinkWatchdog::NoteUnresponsive() { unresponsive_.store(true); }

std::int64_t LinkWatchdog::QuietFor(std::int64_t now_ns) const {
  return now_ns - std::max(last_frame_ns_.load(), last_answer_ns_.load());
}

std::optional<std::string> LinkWatchdog::Verdict(std::int64_t now_ns) const {
  if (control_lost_.load()) {
    return std::string("the camera's control channel was lost (Aravis heartbeat)");
  }
  const std::int64_t quiet_ns = QuietFor(now_ns);
  if (quiet_ns > kSilenceLimitNs) {
    silent_.store(true);
    return "no frame and no control answer from the camera for " +
           std::to_string(quiet_ns / 1'000'000) + " ms";
  }
  return std::nullopt;
}

bool LinkWatchdog::unresponsive() const {
  return control_lost_.load() || unresponsive_.load() || silent_.load();
}

}  // namespace omnipolar::capture
