// The sim's Gaussian sensor noise: a table of 2^21 precomputed samples (Box-Muller from our own
// hash, the same on every platform) read from a per-frame offset, so that a frame's noise is
// deterministic in (seed, frame_index) and the same for a pixel whichever thread renders it.
// The same construction as the central renderer's (scene_renderer.h), for the non-central path.
//
// Thread: immutable after construction.
#pragma once

#include <cstdint>
#include <vector>

namespace omnipolar::capture {

class SensorNoise {
 public:
  static constexpr std::uint32_t kTableSize = 1u << 21;  // > 2 x 1024 x 1024: no repeat a frame

  // std_grey_levels in [0, 50] (int8 samples; the rare tails beyond 2.5 std at 50 are clipped).
  SensorNoise(double std_grey_levels, std::uint64_t seed, int width);

  // The row's samples: width of them, never wrapping.
  const std::int8_t* Row(std::uint64_t frame_index, int row) const;

 private:
  std::uint64_t seed_;
  int width_;
  std::vector<std::int8_t> samples_;  // kTableSize + width (a row never wraps)
};

}  // namespace omnipolar::capture
