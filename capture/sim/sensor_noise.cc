#include "capture/sim/sensor_noise.h"

#include <algorithm>
#include <cmath>

namespace omnipolar::capture {
namespace {

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

}  // namespace

SensorNoise::SensorNoise(double std_grey_levels, std::uint64_t seed, int width)
    : seed_(seed), width_(width), samples_(kTableSize + width) {
  for (std::uint32_t k = 0; k < kTableSize; k += 2) {
    const std::uint64_t h = Mix(seed * 0x2545f4914f6cdd1dULL + k);
    const double r = std::sqrt(-2.0 * std::log(1.0 - Unit(h)));
    const double phi = 2.0 * M_PI * Unit(Mix(h));
    samples_[k] = static_cast<std::int8_t>(
        std::clamp(std::lround(std_grey_levels * r * std::cos(phi)), -127L, 127L));
    samples_[k + 1] = static_cast<std::int8_t>(
        std::clamp(std::lround(std_grey_levels * r * std::sin(phi)), -127L, 127L));
  }
  std::copy_n(samples_.begin(), width, samples_.begin() + kTableSize);
}

const std::int8_t* SensorNoise::Row(std::uint64_t frame_index, int row) const {
  const std::uint32_t offset =
      static_cast<std::uint32_t>(Mix(Mix(seed_) ^ frame_index)) & (kTableSize - 1);
  return &samples_[(offset + static_cast<std::uint32_t>(row) * static_cast<std::uint32_t>(width_)) &
                   (kTableSize - 1)];
}

}  // namespace omnipolar::capture
