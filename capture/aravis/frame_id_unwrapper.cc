#include "capture/aravis/frame_id_unwrapper.h"

namespace omnipolar::capture {
namespace {

constexpr std::uint64_t kMax16 = 0xFFFF;
// 16-bit ids run 1..65535: the id after 65535 is 1, a step of one.
constexpr std::uint64_t kPeriod16 = 0xFFFF;

}  // namespace

std::uint64_t FrameIdUnwrapper::Next(std::uint64_t frame_id) {
  if (!started_) {
    started_ = true;
    extended_ = frame_id > kMax16;
    last_id_ = frame_id;
    return sequence_;
  }
  if (frame_id > kMax16) extended_ = true;
  std::uint64_t step = 1;
  if (frame_id > last_id_) {
    step = frame_id - last_id_;
  } else if (!extended_ && frame_id != 0 && last_id_ - frame_id >= kPeriod16 / 2) {
    step = frame_id + kPeriod16 - last_id_;  // wrapped past 65535
  }
  // Otherwise a repeat or a jump backwards: not a wrap, continue by one.
  missing_ += step - 1;
  sequence_ += step;
  last_id_ = frame_id;
  return sequence_;
}

}  // namespace omnipolar::capture
