#include "capture/aravis/link_watchdog.h"

#include <gtest/gtest.h>

namespace omnipolar::capture {
namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(LinkWatchdog, FramesKeepItAlive) {
  LinkWatchdog w;
  w.Start(0);
  for (std::int64_t t = 0; t < 5000 * kMs; t += 100 * kMs) {
    w.NoteFrame(t);
    EXPECT_FALSE(w.Verdict(t + 50 * kMs)) << t;
  }
  EXPECT_FALSE(w.unresponsive());
}

TEST(LinkWatchdog, ControlAnswersKeepAQuietStreamAlive) {
  // A camera waiting for a software trigger sends no frames but answers register reads.
  LinkWatchdog w;
  w.Start(0);
  EXPECT_FALSE(w.ShouldProbe(100 * kMs));
  EXPECT_TRUE(w.ShouldProbe(LinkWatchdog::kProbeAfterQuietNs));
  for (std::int64_t t = 0; t < 5000 * kMs; t += 300 * kMs) {
    w.NoteControlAnswer(t);
    EXPECT_FALSE(w.Verdict(t + 100 * kMs));
  }
}

TEST(LinkWatchdog, SilenceOverTheLimitIsALossWithinTwoSeconds) {
  LinkWatchdog w;
  w.Start(0);
  w.NoteFrame(1000 * kMs);
  EXPECT_FALSE(w.Verdict(1000 * kMs + LinkWatchdog::kSilenceLimitNs));
  std::optional<std::string> why = w.Verdict(1000 * kMs + LinkWatchdog::kSilenceLimitNs + kMs);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("no frame and no control answer"), std::string::npos) << *why;
  EXPECT_TRUE(w.unresponsive());
  static_assert(LinkWatchdog::kSilenceLimitNs < 2000 * kMs, "DeviceLost must come within 2 s");
}

TEST(LinkWatchdog, ControlLostIsImmediate) {
  LinkWatchdog w;
  w.Start(0);
  w.NoteFrame(10 * kMs);
  w.NoteControlLost();
  ASSERT_TRUE(w.Verdict(11 * kMs));
  EXPECT_TRUE(w.unresponsive());
  w.Start(20 * kMs);  // a new stream starts from a clean slate
  EXPECT_FALSE(w.Verdict(21 * kMs));
  EXPECT_FALSE(w.unresponsive());
}

}  // namespace
}  // namespace omnipolar::capture
