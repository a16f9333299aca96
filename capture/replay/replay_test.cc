#include <gtest/gtest.h>

#include <chrono>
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
