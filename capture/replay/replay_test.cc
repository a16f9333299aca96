#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "capture/backends.h"
#include "capture/replay/frame_files.h"
#include "capture/replay/replay_backend.h"

namespace omnipolar::capture {
namespace {

namespace fs = std::filesystem;

class TempFolder {
 public:
  TempFolder() {
    path_ =
        fs::temp_directory_path() / ("omnipolar_replay_" + std::to_string(std::random_device{}()));
    fs::create_directories(path_);
  }
  ~TempFolder() { fs::remove_all(path_); }
  std::string str() const { return path_.string(); }
  fs::path path() const { return path_; }

 private:
  fs::path path_;
};

Frame RandomFrame(PixelFormat format, std::uint64_t seed) {
  Frame f = AllocateFrame(37, 23, format);  // odd sizes catch stride mistakes
  std::mt19937_64 rng(seed);
  for (size_t i = 0; i < f.size_bytes(); ++i) f.data[i] = static_cast<std::uint8_t>(rng());
  f.sequence = 100 + seed;
  f.timestamp_ns = 1'000'000'000 + static_cast<std::int64_t>(seed) * 20'000'000;
  f.device_id = "sim://?seed=3";
  f.exposure_us = 1234.5;
  f.gain_db = 6.0;
  return f;
}

std::unique_ptr<Backend> Streaming(const std::string& uri, PixelFormat format) {
  Result<std::unique_ptr<Backend>> created = CreateBackend(uri);
  EXPECT_TRUE(created.ok()) << created.status().ToString();
  std::unique_ptr<Backend> b = std::move(created.value());
  EXPECT_TRUE(b->Open().ok());
  CaptureConfig c;
  c.pixel_format = format;
  const Result<Negotiation> n = b->Configure(c);
  EXPECT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_TRUE(b->Start().ok());
  return b;
}

TEST(Replay, RecordedFramesComeBackBitExactWithTheirMetadata) {
  for (PixelFormat format :
       {PixelFormat::kMono8, PixelFormat::kMono16, PixelFormat::kRGB8, PixelFormat::kBayerRG8}) {
    TempFolder folder;
    std::vector<Frame> written;
    for (std::uint64_t i = 0; i < 3; ++i) {
      written.push_back(RandomFrame(format, i));
      ASSERT_TRUE(WriteFrameFiles(written.back(), folder.str(), i).ok());
    }
    for (const auto& entry : fs::directory_iterator(folder.path())) {
      EXPECT_NE(entry.path().extension(), ".tmp") << "a temporary file was left behind";
    }
    std::unique_ptr<Backend> b = Streaming("replay://" + folder.str(), format);
    EXPECT_EQ(b->config().width, 37);
    for (const Frame& expected : written) {
      Result<Frame> got = b->WaitFrame(1000);
      ASSERT_TRUE(got.ok()) << got.status().ToString();
      EXPECT_EQ(got->format, format);
      EXPECT_EQ(got->sequence, expected.sequence);
      EXPECT_EQ(got->timestamp_ns, expected.timestamp_ns);
      EXPECT_EQ(got->device_id, expected.device_id);
      EXPECT_DOUBLE_EQ(got->exposure_us, expected.exposure_us);
      EXPECT_DOUBLE_EQ(got->gain_db, expected.gain_db);
      ASSERT_EQ(got->size_bytes(), expected.size_bytes());
      EXPECT_TRUE(std::equal(expected.data, expected.data + expected.size_bytes(), got->data))
          << PixelFormatName(format) << " frame " << expected.sequence << " differs";
    }
    const Result<Frame> end = b->WaitFrame(100);
    EXPECT_EQ(end.status().code(), ErrorCode::kTimeout);
    EXPECT_NE(end.status().message().find("end of the recording"), std::string::npos);
  }
}

TEST(Replay, LoopsAndKeepsTheRecordedPaceInRealtime) {
  TempFolder folder;
  for (std::uint64_t i = 0; i < 3; ++i) {
    ASSERT_TRUE(WriteFrameFiles(RandomFrame(PixelFormat::kMono8, i), folder.str(), i).ok());
  }
  // Frames were recorded 20 ms apart.
  std::unique_ptr<Backend> b =
      Streaming("replay://" + folder.str() + "?loop=1&realtime=1", PixelFormat::kMono8);
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::uint64_t> sequences;
  for (int i = 0; i < 5; ++i) sequences.push_back(b->WaitFrame(1000)->sequence);
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(sequences, (std::vector<std::uint64_t>{100, 101, 102, 100, 101}));
  // Two intervals of 20 ms in each pass: 40 + 20 ms at the least (a wait is never shorter; how
  // much longer it is depends on the machine and is not asserted).
  EXPECT_GE(elapsed_ms, 55.0);
}

TEST(Replay, PlainImageFolder) {
  TempFolder folder;
  const Frame a = RandomFrame(PixelFormat::kMono8, 1);
  ASSERT_TRUE(WriteFrameFiles(a, folder.str(), 0).ok());
  fs::remove(folder.path() / "frame_000000.json");  // now just an image
  fs::rename(folder.path() / "frame_000000.png", folder.path() / "view.png");
  std::unique_ptr<Backend> b =
      Streaming("replay://" + folder.str() + "?fps=10", PixelFormat::kMono8);
  Result<Frame> got = b->WaitFrame(100);
  ASSERT_TRUE(got.ok());
  EXPECT_TRUE(std::equal(a.data, a.data + a.size_bytes(), got->data));
  EXPECT_EQ(got->sequence, 0u);
}

TEST(Replay, ClearErrors) {
  EXPECT_EQ(CreateBackend("replay://").status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(CreateBackend("replay:///tmp?speed=2").status().code(), ErrorCode::kInvalidArgument);
  auto missing = CreateBackend("replay:///no/such/folder");
  ASSERT_TRUE(missing.ok());
  EXPECT_EQ(missing.value()->Open().code(), ErrorCode::kNotFound);

  TempFolder folder;
  ASSERT_TRUE(WriteFrameFiles(RandomFrame(PixelFormat::kMono8, 0), folder.str(), 0).ok());
  auto b = CreateBackend("replay://" + folder.str());
  ASSERT_TRUE(b.ok() && b.value()->Open().ok());
  CaptureConfig wrong;
  wrong.pixel_format = PixelFormat::kRGB8;
  const Result<Negotiation> n = b.value()->Configure(wrong);
  EXPECT_EQ(n.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(n.status().message().find("Mono8"), std::string::npos);

  // A damaged sidecar is a failed frame with the file named, not a crash.
  std::ofstream(folder.path() / "frame_000000.json") << "{\"width\": 37, \"height\": ";
  std::unique_ptr<Backend> damaged = std::move(CreateBackend("replay://" + folder.str()).value());
  EXPECT_FALSE(damaged->Open().ok());
}

TEST(FrameFiles, HostileDeviceIdsAndAwkwardNumbersRoundTrip) {
  const std::vector<std::string> ids = {
      "he said \"hi\"",                       // quotes
      "C:\\cameras\\left\\",                  // backslashes, one at the end
      "line\nbreak\ttab\r\x01\x1f",           // control characters
      "cam\u00e9ra \u6771\u4eac \U0001F4F7",  // non-ASCII UTF-8
      "{\"device_id\": \"fake\"}, \"x\": ",   // JSON inside the string
      "",
  };
  TempFolder folder;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    Frame frame = RandomFrame(PixelFormat::kMono8, i);
    frame.device_id = ids[i];
    frame.exposure_us = 0.1 + 0.2;  // not 0.3: the last bits must survive
    frame.gain_db = -1e-300;
    frame.timestamp_ns = -9'000'000'000'000'000'000;
    frame.sequence = 18'000'000'000'000'000'000u;  // above INT64_MAX
    frame.complete = i % 2 == 0;
    ASSERT_TRUE(WriteFrameFiles(frame, folder.str(), i).ok()) << i;
    const std::string sidecar = (folder.path() / ("frame_00000" + std::to_string(i) + ".json"));
    const Result<Frame> got = ReadFrameFiles(sidecar);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_EQ(got->device_id, ids[i]);
    EXPECT_EQ(got->exposure_us, frame.exposure_us);  // exactly, not nearly
    EXPECT_EQ(got->gain_db, frame.gain_db);
    EXPECT_EQ(got->timestamp_ns, frame.timestamp_ns);
    EXPECT_EQ(got->sequence, frame.sequence);
    EXPECT_EQ(got->complete, frame.complete);
    EXPECT_TRUE(std::equal(frame.data, frame.data + frame.size_bytes(), got->data));
  }
  for (const auto& entry : fs::directory_iterator(folder.path())) {
    EXPECT_NE(entry.path().extension(), ".tmp") << "a temporary file was left behind";
  }
}

TEST(FrameFiles, WhatJsonCannotHoldIsRefusedBeforeAnythingIsWritten) {
  TempFolder folder;
  Frame frame = RandomFrame(PixelFormat::kMono8, 0);
  frame.device_id = "bad \xff\xfe utf-8";
  Status s = WriteFrameFiles(frame, folder.str(), 0);
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.message().find("UTF-8"), std::string::npos) << s.message();
  frame.device_id = "fine";
  frame.exposure_us = std::nan("");
  s = WriteFrameFiles(frame, folder.str(), 0);
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.message().find("exposure_us"), std::string::npos) << s.message();
  EXPECT_TRUE(fs::is_empty(folder.path())) << "a refused frame left files";
}

TEST(FrameFiles, ABadSidecarIsAClearErrorNamingTheFileAndTheField) {
  TempFolder folder;
  ASSERT_TRUE(WriteFrameFiles(RandomFrame(PixelFormat::kMono8, 0), folder.str(), 0).ok());
  const fs::path sidecar = folder.path() / "frame_000000.json";
  const std::string good =
      R"({"width": 37, "height": 23, "pixel_format": "Mono8", "device_id": "d"})";
  ASSERT_TRUE(ReadFrameFiles(sidecar.string()).ok());
  struct Case {
    std::string text;
    std::string says;  // what the message must contain
  };
  const std::vector<Case> cases = {
      {R"({"width": 37, "height": )", "not JSON"},
      {R"([37, 23, "Mono8"])", "must be a JSON object, not array"},
      {R"({"width": 37, "height": 23})", "needs the field \"pixel_format\""},
      {R"({"width": "37", "height": 23, "pixel_format": "Mono8"})",
       "field \"width\" must be an integer, not string \"37\""},
      {R"({"width": 37, "height": 23, "pixel_format": "Mono9"})", "unknown pixel_format \"Mono9\""},
      {R"({"width": 37, "height": 23, "pixel_format": "Mono8", "device_id": 7})",
       "field \"device_id\" must be a string, not number 7"},
      {R"({"width": 37, "height": 23, "pixel_format": "Mono8", "complete": "yes"})",
       "field \"complete\" must be true or false, not string \"yes\""},
      {R"({"width": 37, "height": 23, "pixel_format": "Mono8", "sequence": -1})",
       "field \"sequence\" must be an integer >= 0, not number -1"},
      {R"({"width": 38, "height": 23, "pixel_format": "Mono8"})", "does not match its sidecar"},
  };
  for (const Case& c : cases) {
    std::ofstream(sidecar, std::ios::trunc) << c.text;
    const Result<Frame> got = ReadFrameFiles(sidecar.string());
    ASSERT_FALSE(got.ok()) << c.text;
    EXPECT_EQ(got.status().code(), ErrorCode::kIoError) << c.text;
    EXPECT_NE(got.status().message().find(c.says), std::string::npos)
        << c.text << " -> " << got.status().message();
    EXPECT_NE(got.status().message().find("frame_000000."), std::string::npos)
        << got.status().message();
  }
  std::ofstream(sidecar, std::ios::trunc) << good;
  EXPECT_TRUE(ReadFrameFiles(sidecar.string()).ok());  // and a good one reads again
}

TEST(Replay, SoftwareTriggerReleasesOneFrameATrigger) {
  TempFolder folder;
  for (std::uint64_t i = 0; i < 2; ++i) {
    ASSERT_TRUE(WriteFrameFiles(RandomFrame(PixelFormat::kMono8, i), folder.str(), i).ok());
  }
  auto created = CreateBackend("replay://" + folder.str());
  std::unique_ptr<Backend> b = std::move(created.value());
  ASSERT_TRUE(b->Open().ok());
  CaptureConfig c;
  c.trigger = TriggerMode::kSoftware;
  ASSERT_TRUE(b->Configure(c).ok());
  ASSERT_TRUE(b->Start().ok());
  EXPECT_EQ(b->WaitFrame(20).status().code(), ErrorCode::kTimeout);
  ASSERT_TRUE(b->Trigger().ok());
  EXPECT_TRUE(b->WaitFrame(20).ok());
  EXPECT_EQ(b->WaitFrame(20).status().code(), ErrorCode::kTimeout);
}

}  // namespace
}  // namespace omnipolar::capture
