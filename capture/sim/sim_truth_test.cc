// sim:// with a true camera that differs from the believed one: its URI parameters, the values
// it refuses (naming the parameter), camera records, and the exact default kept on the central
// path byte for byte.
#include "capture/sim/sim_truth.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "capture/sim/scene.h"
#include "capture/sim/scene_renderer.h"
#include "capture/sim/sim_backend.h"

namespace omnipolar::capture {
namespace {

constexpr double kDeg = M_PI / 180.0;

Result<SimOptions> Parse(const std::string& text) {
  Result<DeviceUri> uri = ParseDeviceUri(text);
  EXPECT_TRUE(uri.ok()) << text;
  return SimOptionsFromUri(uri.value());
}

// Open's verdict on a URI: the parse and the truth's check.
Status OpenStatus(const std::string& text) {
  Result<SimOptions> options = Parse(text);
  if (!options.ok()) return options.status();
  SimBackend sim(text, options.value());
  return sim.Open();
}

TEST(SimTruth, ParsesOffsetTiltAndDistortion) {
  Result<SimOptions> o = Parse(
      "sim://?offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3&distortion=-0.1,"
      "0.02,0.001,-0.002");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  const SimTruth& t = o.value().truth;
  EXPECT_EQ(t.offset_mm, Eigen::Vector3d(0.8, -0.6, 1.5));
  EXPECT_NEAR(t.tilt_rad.x(), 0.5 * kDeg, 1e-15);
  EXPECT_NEAR(t.tilt_rad.y(), -0.3 * kDeg, 1e-15);
  EXPECT_EQ(t.distortion, (RadTan{-0.1, 0.02, 0.001, -0.002}));
  EXPECT_FALSE(t.exact());
  EXPECT_TRUE(Parse("sim://?scene=room").value().truth.exact());
}

TEST(SimTruth, RefusesBadValuesNamingTheParameter) {
  const std::pair<const char*, const char*> cases[] = {
      {"sim://?offset_mm=nan,0,0", "offset_mm"},
      {"sim://?offset_mm=1,2", "offset_mm"},
      {"sim://?offset_mm=1,2,3,4", "offset_mm"},
      {"sim://?offset_mm=1;2;3", "offset_mm"},
      {"sim://?tilt_deg=0.5", "tilt_deg"},
      {"sim://?tilt_deg=inf,0", "tilt_deg"},
      {"sim://?distortion=0.1,0,0", "distortion"},
      {"sim://?camera=/nonexistent/camera.json", "camera=/nonexistent/camera.json"},
  };
  for (const auto& [uri, name] : cases) {
    const Result<SimOptions> o = Parse(uri);
    ASSERT_FALSE(o.ok()) << uri;
    EXPECT_EQ(o.status().code(), ErrorCode::kInvalidArgument) << uri;
    EXPECT_NE(o.status().message().find(name), std::string::npos) << o.status().message();
  }
}

TEST(SimTruth, OpenRefusesATruthThatCannotBeRenderedNamingTheParameter) {
  const std::pair<const char*, const char*> cases[] = {
      {"sim://?tilt_deg=10,0", "tilt_deg"},  // 10 deg is an assembly error
      {"sim://?tilt_deg=0,-12", "tilt_deg"},
      {"sim://?offset_mm=60,0,0", "offset_mm"},      // the mirror leaves the frame
      {"sim://?offset_mm=0,0,80", "offset_mm"},      // the lens centre beyond the mirror
      {"sim://?distortion=-3,0,0,0", "distortion"},  // folds over inside the rim
  };
  for (const auto& [uri, name] : cases) {
    const Status s = OpenStatus(uri);
    ASSERT_FALSE(s.ok()) << uri;
    EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument) << uri;
    EXPECT_NE(s.message().find(name), std::string::npos) << s.message();
  }
  EXPECT_TRUE(OpenStatus("sim://?offset_mm=2,-2,3&tilt_deg=1,-1").ok());
  EXPECT_TRUE(OpenStatus("sim://?tilt_deg=9.9,0").ok());
}

TEST(SimTruth, OffsetAndTiltNeedAPerspectiveLens) {
  SimOptions options = Parse("sim://?offset_mm=1,0,0").value();
  Eigen::Matrix3d K;
  K << 12.0, 0.0, 512.0, 0.0, 12.0, 512.0, 0.0, 0.0, 1.0;
  options.camera = std::make_shared<ParabolicCamera>(20.0, K, Eigen::Matrix3d::Identity(), 40.0);
  SimBackend sim("sim://?offset_mm=1,0,0", options);
  const Status s = sim.Open();
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.message().find("hyperbolic or elliptic"), std::string::npos) << s.message();
}

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

constexpr const char* kRecord = R"({
  "format": "omnipolar-camera", "version": 1, "model": "hyperbolic",
  "parameters": {"a_mm": 28.1, "b_mm": 23.4},
  "K": [[1310.0, 0.0, 512.5], [0.0, 1305.0, 510.0], [0.0, 0.0, 1.0]],
  "Rc": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
  "distortion": {"model": "radtan", "k1": -0.05, "k2": 0.0, "p1": 0.0, "p2": 0.0},
  "rim_radius_mm": 29.0, "image_size_px": [1024, 1024], "rim_circle_px": null
})";

TEST(SimTruth, ACameraRecordIsTheTrueCamera) {
  const std::string path = WriteFile("true_camera.json", kRecord);
  Result<SimOptions> o = Parse("sim://?camera=" + path + "&offset_mm=0.2,0,0");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  const SimTruth& t = o.value().truth;
  ASSERT_TRUE(t.camera);
  EXPECT_EQ(t.camera->K()(0, 0), 1310.0);
  EXPECT_EQ(t.camera->rim_radius(), 29.0);
  EXPECT_EQ(t.distortion[0], -0.05);
  EXPECT_EQ(t.offset_mm.x(), 0.2);
  EXPECT_TRUE(OpenStatus("sim://?camera=" + path).ok());
  // The record's lens and the URI's: ambiguous.
  const Result<SimOptions> both = Parse("sim://?camera=" + path + "&distortion=0.1,0,0,0");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.status().message().find("distortion"), std::string::npos);
}

TEST(SimTruth, ABadCameraRecordIsRefusedNamingTheFileAndTheField) {
  const std::string not_json = WriteFile("bad1.json", "{ not json");
  const std::string other = WriteFile("bad2.json", R"({"format": "something", "version": 1})");
  std::string missing = kRecord;
  missing.replace(missing.find("\"K\""), 3, "\"k\"");
  const std::string no_k = WriteFile("bad3.json", missing);
  std::string parabolic = kRecord;
  parabolic.replace(parabolic.find("hyperbolic"), 10, "parabolic");
  const std::string para = WriteFile("bad4.json", parabolic);
  for (const auto& [path, what] : {std::pair{not_json, "not JSON"},
                                   {other, "version 1"},
                                   {no_k, "missing"},
                                   {para, "hyperbolic or elliptic"}}) {
    const Result<SimOptions> o = Parse("sim://?camera=" + path);
    ASSERT_FALSE(o.ok()) << path;
    EXPECT_NE(o.status().message().find(path), std::string::npos) << o.status().message();
    EXPECT_NE(o.status().message().find(what), std::string::npos) << o.status().message();
  }
}

// The exact default stays on the central path: the backend's frames are the SceneRenderer's
// bytes for the same camera, pose and noise.
TEST(SimTruth, TheExactDefaultRendersTheCentralRenderersBytes) {
  SimOptions options = Parse("sim://?noise=1&fps=0").value();
  SimBackend sim("sim://?noise=1&fps=0", options);
  ASSERT_TRUE(sim.Open().ok());
  CaptureConfig config;
  config.trigger = TriggerMode::kSoftware;
  ASSERT_TRUE(sim.Configure(config).ok());
  ASSERT_TRUE(sim.Start().ok());
  ASSERT_TRUE(sim.Trigger().ok());
  Result<Frame> frame = sim.WaitFrame(10000);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  SceneRendererOptions render;
  render.noise_grey_levels = 1.0;
  render.noise_seed = 0;
  SceneRenderer central(DefaultSimCamera(), 1024, 1024,
                        std::make_shared<const Scene>(SceneKind::kRoom, 0), render);
  std::vector<std::uint8_t> expected(1024 * 1024);
  central.Render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), expected.data(), 1024,
                 frame.value().sequence);
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), frame.value().data));
}

}  // namespace
}  // namespace omnipolar::capture
