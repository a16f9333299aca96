// Turns the frame ids a GigE Vision camera puts on its frames into a per-stream sequence that
// starts at 0 and grows by one per frame the camera sent, so that a gap in Frame::sequence is a
// lost frame.
//
// Conventions: GigE Vision 1.x block ids are 16 bits, never 0, and wrap 65535 -> 1 (Aravis' fake
// camera starts near 65400 to exercise that); GigE Vision 2.x extended ids and USB3 Vision ids
// are 64 bits and do not wrap in practice. An id above 0xFFFF switches the unwrapper to 64-bit
// arithmetic for the rest of the stream. An id that goes backwards by less than half the 16-bit
// range is not a wrap (a reordered or restarted stream): it continues the sequence by one and
// rebases, so the sequence never repeats.
// Threading: not thread-safe; one per stream, fed in arrival order.
#pragma once

#include <cstdint>

namespace omnipolar::capture {

class FrameIdUnwrapper {
 public:
  // The sequence number of the frame with this device id.
  std::uint64_t Next(std::uint64_t frame_id);
  // Frames the camera sent that never arrived (sum of the gaps so far).
  std::uint64_t missing() const { return missing_; }
  bool started() const { return started_; }
  void Reset() { *this = FrameIdUnwrapper(); }

 private:
  bool started_ = false;
  bool extended_ = false;
  std::uint64_t last_id_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint64_t missing_ = 0;
};

}  // namespace omnipolar::capture
