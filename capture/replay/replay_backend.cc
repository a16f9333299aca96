#include "capture/replay/replay_backend.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include "capture/replay/frame_files.h"

namespace omnipolar::capture {
namespace {

namespace fs = std::filesystem;

bool IsImage(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".pgm" || ext == ".ppm" || ext == ".jpg" || ext == ".jpeg" ||
         ext == ".tif" || ext == ".tiff" || ext == ".bmp";
}

struct ReplayParams {
  bool loop = false;
  bool realtime = false;
  double fps = 30.0;  // for plain image folders, which carry no timestamps
};

class ReplayBackend : public Backend {
 public:
  ReplayBackend(std::string uri, std::string folder, ReplayParams params)
      : Backend(std::move(uri)), folder_(std::move(folder)), params_(params) {}
  std::string backend_name() const override { return "replay"; }
  std::string model() const override {
    return (recorded_ ? "recording of " : "images in ") + folder_;
  }

 protected:
  Status OpenDevice() override {
    Result<std::vector<std::string>> sidecars = ListRecordedFrames(folder_);
    if (!sidecars.ok()) return sidecars.status();
    files_ = sidecars.value();
    recorded_ = !files_.empty();
    if (!recorded_) {
      for (const auto& entry : fs::directory_iterator(folder_)) {
        if (entry.is_regular_file() && IsImage(entry.path())) files_.push_back(entry.path());
      }
      std::sort(files_.begin(), files_.end());
    }
    if (files_.empty()) {
      return Status(ErrorCode::kNotFound,
                    "no recorded frames (frame_*.json) or images in " + folder_);
    }
    // The first frame fixes the size and format that the whole replay must keep.
    Result<Frame> first = Read(0);
    if (!first.ok()) return first.status();
    first_ = first.value();
    return Status::Ok();
  }

  Negotiation ValidateConfig(const CaptureConfig& requested) const override {
    Negotiation n;
    n.config = requested;
    const auto fix = [&](int* value, int recorded, const char* name) {
      if (*value == recorded) return;
      if (*value != 0) {
        n.validity = ConfigValidity::kAdjusted;
        n.notes.push_back(std::string(name) + " " + std::to_string(*value) + " -> " +
                          std::to_string(recorded) + " (the recording's)");
      }
      *value = recorded;
    };
    fix(&n.config.width, first_.width, "width");
    fix(&n.config.height, first_.height, "height");
    if (requested.offset_x != 0 || requested.offset_y != 0) {
      n.validity = ConfigValidity::kInvalid;
      n.notes.push_back("a replay cannot crop: offset_x and offset_y must be 0");
    }
    if (requested.pixel_format != first_.format) {
      n.validity = ConfigValidity::kInvalid;
      n.notes.push_back("the recording is " + std::string(PixelFormatName(first_.format)) +
                        ", not " + std::string(PixelFormatName(requested.pixel_format)));
    }
    return n;
  }

  Status ApplyConfig(const CaptureConfig&) override { return Status::Ok(); }

  Status StartDevice() override {
    next_ = 0;
    pending_triggers_ = 0;
    started_ns_ = MonotonicNowNs();
    return Status::Ok();
  }
  Status StopDevice() override { return Status::Ok(); }
  void CloseDevice() override { files_.clear(); }

  Result<Frame> WaitDeviceFrame(int timeout_ms) override {
    if (config().trigger == TriggerMode::kSoftware && pending_triggers_ == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return Status(ErrorCode::kTimeout, "no Trigger() within " + std::to_string(timeout_ms) +
                                             " ms (software trigger mode)");
    }
    if (next_ >= files_.size()) {
      if (!params_.loop) {
        return Status(ErrorCode::kTimeout,
                      "end of the recording (" + std::to_string(files_.size()) + " frames)");
      }
      next_ = 0;
      started_ns_ = MonotonicNowNs();
    }
    Result<Frame> frame = Read(next_);
    if (!frame.ok()) {
      ++failures_;
      ++next_;
      return frame.status();
    }
    if (params_.realtime) WaitForRecordedTime(frame.value(), timeout_ms);
    ++next_;
    if (pending_triggers_ > 0) --pending_triggers_;
    return frame;
  }

  Status SendTrigger() override {
    ++pending_triggers_;
    return Status::Ok();
  }

  StreamStats DeviceStats() const override {
    StreamStats s;
    s.failures = failures_;
    return s;
  }

 private:
  Result<Frame> Read(size_t index) const {
    if (recorded_) return ReadFrameFiles(files_[index]);
    Result<Frame> frame = ReadImageFile(files_[index]);
    if (!frame.ok()) return frame;
    frame->sequence = index;
    frame->timestamp_ns = static_cast<std::int64_t>(index * 1e9 / params_.fps);
    frame->device_id = uri();
    return frame;
  }

  // Keeps the recorded spacing: frame k is released at start + (t_k - t_0).
  void WaitForRecordedTime(const Frame& frame, int timeout_ms) const {
    const std::int64_t due = started_ns_ + (frame.timestamp_ns - first_.timestamp_ns);
    const std::int64_t wait_ns =
        std::min<std::int64_t>(due - MonotonicNowNs(), std::int64_t{timeout_ms} * 1000000);
    if (wait_ns > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait_ns));
  }

  std::string folder_;
  ReplayParams params_;
  std::vector<std::string> files_;
  bool recorded_ = false;
  Frame first_;
  size_t next_ = 0;
  int pending_triggers_ = 0;
  std::int64_t started_ns_ = 0;
  std::uint64_t failures_ = 0;
};

}  // namespace

Result<std::unique_ptr<Backend>> CreateReplayBackend(const DeviceUri& uri) {
  if (uri.target.empty()) {
    return Status(ErrorCode::kInvalidArgument, "replay:// needs a folder: replay:///path/to/run");
  }
  ReplayParams params;
  for (const auto& [key, value] : uri.params) {
    if (key == "loop") {
      params.loop = value == "1" || value == "true";
    } else if (key == "realtime") {
      params.realtime = value == "1" || value == "true";
    } else if (key == "fps") {
      try {
        params.fps = std::stod(value);
      } catch (const std::exception&) {
        params.fps = 0.0;
      }
      if (!(params.fps > 0.0)) {
        return Status(ErrorCode::kInvalidArgument, "replay fps must be > 0, got '" + value + "'");
      }
    } else {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown replay:// parameter '" + key + "' (known: loop, realtime, fps)");
    }
  }
  return std::unique_ptr<Backend>(new ReplayBackend(uri.text, uri.target, params));
}

std::vector<DeviceInfo> ListReplayDevices() { return {}; }  // a replay is named, not found

}  // namespace omnipolar::capture
