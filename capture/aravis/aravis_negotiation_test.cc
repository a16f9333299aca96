// The negotiation rules against a synthetic camera with machine-vision increments; the peer
// tests (aravis_backend_test.cc) run the same rules against real GigE Vision cameras.
#include "capture/aravis/aravis_negotiation.h"

#include <gtest/gtest.h>

namespace omnipolar::capture {
namespace {

AravisLimits PulnixLike() {
  AravisLimits l;
  l.sensor_width = 1024;
  l.sensor_height = 1024;
  l.width = {16, 1024, 16};
  l.height = {8, 1024, 2};
  l.offset_x = {0, 1008, 8};
  l.offset_y = {0, 1016, 2};
  l.current_width = 1024;
  l.current_height = 768;
  l.formats = {PixelFormat::kMono8, PixelFormat::kMono16};
  l.other_format_names = {"YUV422Packed"};
  l.frame_rate_hz = DoubleRange{1.0, 120.0};
  l.exposure_us = DoubleRange{20.0, 1e6};
  l.gain_db = DoubleRange{0.0, 18.0};
  l.software_trigger = true;
  return l;
}

TEST(AravisNegotiation, ARequestWithinTheLimitsIsValid) {
  CaptureConfig c;
  c.width = 640;
  c.height = 480;
  c.offset_x = 192;
  c.offset_y = 272;
  c.frame_rate_hz = 30.0;
  c.exposure_us = 5000.0;
  c.gain_db = 6.0;
  c.trigger = TriggerMode::kSoftware;
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  EXPECT_EQ(n.validity, ConfigValidity::kValid);
  EXPECT_TRUE(n.notes.empty());
  EXPECT_EQ(n.config.width, 640);
  EXPECT_EQ(n.config.offset_x, 192);
}

TEST(AravisNegotiation, ZeroSizeMeansTheCurrentOne) {
  Negotiation n = NegotiateAravisConfig(PulnixLike(), CaptureConfig{});
  EXPECT_EQ(n.validity, ConfigValidity::kValid);
  EXPECT_EQ(n.config.width, 1024);
  EXPECT_EQ(n.config.height, 768);
}

TEST(AravisNegotiation, RegionIsRoundedToIncrementsAndKeptOnTheSensor) {
  CaptureConfig c;
  c.width = 650;     // -> 640 (step 16)
  c.height = 481;    // -> 480 (step 2)
  c.offset_x = 900;  // > 1024 - 640 = 384 -> 384
  c.offset_y = 13;   // -> 12 (step 2)
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  EXPECT_EQ(n.validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n.config.width, 640);
  EXPECT_EQ(n.config.height, 480);
  EXPECT_EQ(n.config.offset_x, 384);
  EXPECT_EQ(n.config.offset_y, 12);
  EXPECT_EQ(n.notes.size(), 4u);
  EXPECT_LE(n.config.offset_x + n.config.width, 1024);
}

TEST(AravisNegotiation, OversizeIsClampedToTheSensor) {
  CaptureConfig c;
  c.width = 4000;
  c.height = 4;
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  EXPECT_EQ(n.validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(n.config.width, 1024);
  EXPECT_EQ(n.config.height, 8);
}

TEST(AravisNegotiation, AFormatTheCameraDoesNotOfferIsInvalidWithTheOfferedList) {
  CaptureConfig c;
  c.pixel_format = PixelFormat::kRGB8;
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  ASSERT_EQ(n.validity, ConfigValidity::kInvalid);
  ASSERT_EQ(n.notes.size(), 1u);
  EXPECT_NE(n.notes[0].find("RGB8 is not offered"), std::string::npos) << n.notes[0];
  EXPECT_NE(n.notes[0].find("Mono8, Mono16"), std::string::npos) << n.notes[0];
  EXPECT_NE(n.notes[0].find("YUV422Packed"), std::string::npos) << n.notes[0];
}

TEST(AravisNegotiation, RatesExposureAndGainAreClamped) {
  CaptureConfig c;
  c.frame_rate_hz = 500.0;
  c.exposure_us = 1.0;
  c.gain_db = 30.0;
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  EXPECT_EQ(n.validity, ConfigValidity::kAdjusted);
  EXPECT_DOUBLE_EQ(n.config.frame_rate_hz, 120.0);
  EXPECT_DOUBLE_EQ(*n.config.exposure_us, 20.0);
  EXPECT_DOUBLE_EQ(*n.config.gain_db, 18.0);
  EXPECT_EQ(n.notes.size(), 3u);
}

TEST(AravisNegotiation, FreeRunStaysZero) {
  CaptureConfig c;
  c.frame_rate_hz = 0.0;
  Negotiation n = NegotiateAravisConfig(PulnixLike(), c);
  EXPECT_EQ(n.validity, ConfigValidity::kValid);
  EXPECT_EQ(n.config.frame_rate_hz, 0.0);
}

TEST(AravisNegotiation, MissingControlsAreInvalidOrAdjusted) {
  AravisLimits l = PulnixLike();
  l.frame_rate_hz.reset();
  l.exposure_us.reset();
  l.software_trigger = false;
  CaptureConfig c;
  c.frame_rate_hz = 30.0;
  Negotiation rate = NegotiateAravisConfig(l, c);
  EXPECT_EQ(rate.validity, ConfigValidity::kAdjusted);
  EXPECT_EQ(rate.config.frame_rate_hz, 0.0);

  c = {};
  c.exposure_us = 1000.0;
  EXPECT_EQ(NegotiateAravisConfig(l, c).validity, ConfigValidity::kInvalid);
  c = {};
  c.trigger = TriggerMode::kSoftware;
  Negotiation trigger = NegotiateAravisConfig(l, c);
  EXPECT_EQ(trigger.validity, ConfigValidity::kInvalid);
  EXPECT_NE(trigger.notes[0].find("software trigger"), std::string::npos);
}

}  // namespace
}  // namespace omnipolar::capture
