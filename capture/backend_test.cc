// The state machine of Backend: every legal transition works and every illegal one is refused
// with kWrongState, changing nothing. A scripted backend stands in for a device here; the real
// backends run the same sequence against their peers in their own tests.
#include "capture/backend.h"

#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <set>
#include <vector>

namespace omnipolar::capture {
namespace {

class ScriptedBackend : public Backend {
 public:
  ScriptedBackend() : Backend("scripted://") {}
  std::string backend_name() const override { return "scripted"; }
  std::vector<std::string> calls;
  ErrorCode next_frame = ErrorCode::kOk;

 protected:
  Status OpenDevice() override {
    calls.push_back("open");
    return Status::Ok();
  }
  Negotiation ValidateConfig(const CaptureConfig& requested) const override {
    Negotiation n;
    n.config = requested;
    n.config.width = AdjustInt("width", requested.width, 16, 640, 16, &n);
    return n;
  }
  Status ApplyConfig(const CaptureConfig&) override {
    calls.push_back("apply");
    return {};
  }
  Status StartDevice() override {
    calls.push_back("start");
    return Status::Ok();
  }
  Status StopDevice() override {
    calls.push_back("stop");
    return Status::Ok();
  }
  void CloseDevice() override { calls.push_back("close"); }
  Result<Frame> WaitDeviceFrame(int) override {
    if (next_frame != ErrorCode::kOk) return Status(next_frame, "scripted");
    return AllocateFrame(4, 4, PixelFormat::kMono8);
  }
};

using Call = std::function<Status(ScriptedBackend&)>;

Status Configured(ScriptedBackend& b) {
  CaptureConfig c;
  c.width = 320;
  return b.Configure(c).status();
}

struct NamedCall {
  const char* name;
  Call call;
};

std::vector<NamedCall> AllCalls() {
  return {
      {"Open", [](ScriptedBackend& b) { return b.Open(); }},
      {"Configure", Configured},
      {"Validate", [](ScriptedBackend& b) { return b.Validate(CaptureConfig{}).status(); }},
      {"Start", [](ScriptedBackend& b) { return b.Start(); }},
      {"Stop", [](ScriptedBackend& b) { return b.Stop(); }},
      {"WaitFrame", [](ScriptedBackend& b) { return b.WaitFrame(10).status(); }},
      {"Trigger", [](ScriptedBackend& b) { return b.Trigger(); }},
  };
}

// Brings a fresh backend to `state` through legal calls.
void Reach(ScriptedBackend& b, DeviceState state) {
  if (state >= DeviceState::kOpen) {
    ASSERT_TRUE(b.Open().ok());
  }
  if (state >= DeviceState::kConfigured) {
    ASSERT_TRUE(Configured(b).ok());
  }
  if (state >= DeviceState::kStreaming) {
    ASSERT_TRUE(b.Start().ok());
  }
  ASSERT_EQ(b.state(), state);
}

TEST(BackendStateMachine, EveryIllegalTransitionIsRefusedAndChangesNothing) {
  // Which calls each state allows (Trigger also needs the software trigger mode).
  const std::map<DeviceState, std::set<std::string>> allowed = {
      {DeviceState::kClosed, {"Open"}},
      {DeviceState::kOpen, {"Configure", "Validate"}},
      {DeviceState::kConfigured, {"Configure", "Validate", "Start"}},
      {DeviceState::kStreaming, {"Stop", "WaitFrame"}},
  };
  int refused = 0;
  for (const auto& [state, ok_calls] : allowed) {
    for (const NamedCall& c : AllCalls()) {
      ScriptedBackend b;
      Reach(b, state);
      const std::vector<std::string> calls_before = b.calls;
      const Status s = c.call(b);
      if (ok_calls.count(c.name)) {
        EXPECT_TRUE(s.ok()) << c.name << " in " << DeviceStateName(state) << ": " << s.ToString();
        continue;
      }
      ++refused;
      EXPECT_EQ(s.code(), ErrorCode::kWrongState)
          << c.name << " in " << DeviceStateName(state) << ": " << s.ToString();
      EXPECT_EQ(b.state(), state) << c.name;
      EXPECT_EQ(b.calls, calls_before) << c.name << " reached the device";
    }
  }
  EXPECT_EQ(refused, 7 * 4 - 8);
}

TEST(BackendStateMachine, CloseFromAnyStateStopsFirst) {
  for (DeviceState state : {DeviceState::kClosed, DeviceState::kOpen, DeviceState::kConfigured,
                            DeviceState::kStreaming}) {
    ScriptedBackend b;
    Reach(b, state);
    EXPECT_TRUE(b.Close().ok());
    EXPECT_EQ(b.state(), DeviceState::kClosed);
    if (state == DeviceState::kStreaming) {
      ASSERT_GE(b.calls.size(), 2u);
      EXPECT_EQ(b.calls[b.calls.size() - 2], "stop");
    }
  }
}

TEST(BackendStateMachine, InvalidConfigurationChangesNothing) {
  ScriptedBackend b;
  Reach(b, DeviceState::kConfigured);
  const int width_before = b.config().width;
  CaptureConfig bad;
  bad.buffer_count = 1;
  const Result<Negotiation> r = b.Configure(bad);
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("buffer_count"), std::string::npos);
  EXPECT_EQ(b.state(), DeviceState::kConfigured);
  EXPECT_EQ(b.config().width, width_before);
}

TEST(BackendStateMachine, NegotiationAdjustsAndSaysSo) {
  ScriptedBackend b;
  Reach(b, DeviceState::kOpen);
  CaptureConfig c;
  c.width = 1000;
  const Result<Negotiation> r = b.Configure(c);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(b.config().width, 640);
  ASSERT_EQ(r->notes.size(), 1u);
}

TEST(BackendStateMachine, SoftwareTriggerOnlyInSoftwareMode) {
  ScriptedBackend b;
  Reach(b, DeviceState::kOpen);
  CaptureConfig c;
  c.width = 320;
  c.trigger = TriggerMode::kSoftware;
  ASSERT_TRUE(b.Configure(c).ok());
  ASSERT_TRUE(b.Start().ok());
  EXPECT_EQ(b.Trigger().code(), ErrorCode::kUnsupported);  // this backend has none
}

TEST(BackendStateMachine, DeviceLostClosesAndReopens) {
  ScriptedBackend b;
  Reach(b, DeviceState::kStreaming);
  b.next_frame = ErrorCode::kDeviceLost;
  EXPECT_EQ(b.WaitFrame(10).status().code(), ErrorCode::kDeviceLost);
  EXPECT_EQ(b.state(), DeviceState::kClosed);
  b.next_frame = ErrorCode::kOk;
  Reach(b, DeviceState::kStreaming);
  EXPECT_TRUE(b.WaitFrame(10).ok());
  EXPECT_EQ(b.stats().completed, 1u);
}

TEST(BackendStateMachine, TimeoutsAreCounted) {
  ScriptedBackend b;
  Reach(b, DeviceState::kStreaming);
  b.next_frame = ErrorCode::kTimeout;
  EXPECT_EQ(b.WaitFrame(10).status().code(), ErrorCode::kTimeout);
  EXPECT_EQ(b.state(), DeviceState::kStreaming);
  EXPECT_EQ(b.stats().timeouts, 1u);
  EXPECT_EQ(b.WaitFrame(-1).status().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace omnipolar::capture
