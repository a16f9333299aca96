#include "capture/replay/frame_files.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace omnipolar::capture {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

std::string Stem(std::uint64_t index) {
  std::ostringstream out;
  out << "frame_" << std::setw(6) << std::setfill('0') << index;
  return out.str();
}

Status SystemError(const std::string& what, const fs::path& path) {
  return Status(ErrorCode::kIoError, what + " " + path.string() + ": " + std::strerror(errno));
}

Status FsyncPath(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return SystemError("cannot open", path);
  const bool synced = ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  errno = saved;
  return synced ? Status::Ok() : SystemError("cannot fsync", path);
}

// The bytes go to <path>.tmp, are fsynced, renamed over <path> (atomic on POSIX), and the
// folder is fsynced so that the rename survives a power cut too: a reader finds the complete
// file or none (docs/design.md §5, the same rule as the service's store).
Status WriteAtomically(const fs::path& path, const std::string& bytes) {
  const fs::path tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return SystemError("cannot create", tmp);
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const Status error = SystemError("cannot write", tmp);
      ::close(fd);
      ::unlink(tmp.c_str());
      return error;
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const Status error = SystemError("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return error;
  }
  if (::close(fd) != 0) {
    const Status error = SystemError("cannot close", tmp);
    ::unlink(tmp.c_str());
    return error;
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const Status error = SystemError("cannot rename to", path);
    ::unlink(tmp.c_str());
    return error;
  }
  return FsyncPath(path.parent_path().empty() ? fs::path(".") : path.parent_path(),
                   O_RDONLY | O_DIRECTORY);
}

// The sidecar's fields, checked one by one: a wrong type names the field, what it must be and
// what the file has.
class Sidecar {
 public:
  Sidecar(const Json& json, std::string path) : json_(json), path_(std::move(path)) {}

  // Sets *out from the field `key`, if present; false (with error()) if it has another type.
  template <typename T>
  bool Get(const char* key, T* out, bool required) {
    const auto it = json_.find(key);
    if (it == json_.end()) {
      if (required) Fail(std::string("needs the field \"") + key + "\"");
      return !required;
    }
    const bool fits = [&] {
      if constexpr (std::is_same_v<T, bool>) return it->is_boolean();
      if constexpr (std::is_same_v<T, std::string>) return it->is_string();
      if constexpr (std::is_floating_point_v<T>) return it->is_number();
      if constexpr (std::is_unsigned_v<T>) return it->is_number_unsigned();
      return it->is_number_integer();
    }();
    if (!fits) {
      Fail(std::string("field \"") + key + "\" must be " + Expected<T>() + ", not " +
           it->type_name() + " " + it->dump());
      return false;
    }
    *out = it->template get<T>();
    return true;
  }

  const Status& error() const { return error_; }

 private:
  template <typename T>
  static const char* Expected() {
    if constexpr (std::is_same_v<T, bool>) return "true or false";
    if constexpr (std::is_same_v<T, std::string>) return "a string";
    if constexpr (std::is_floating_point_v<T>) return "a number";
    if constexpr (std::is_unsigned_v<T>) return "an integer >= 0";
    return "an integer";
  }
  void Fail(const std::string& why) { error_ = Status(ErrorCode::kIoError, path_ + ": " + why); }

  const Json& json_;
  std::string path_;
  Status error_;
};

cv::Mat AsMat(const Frame& frame) {
  const int type = frame.format == PixelFormat::kMono16 ? CV_16UC1
                   : frame.format == PixelFormat::kRGB8 ? CV_8UC3
                                                        : CV_8UC1;
  return cv::Mat(frame.height, frame.width, type, frame.data, frame.stride_bytes);
}

}  // namespace

Status WriteFrameFiles(const Frame& frame, const std::string& folder, std::uint64_t index) {
  if (!frame.data || frame.width <= 0 || frame.height <= 0) {
    return Status(ErrorCode::kInvalidArgument, "cannot record an empty frame");
  }
  cv::Mat image = AsMat(frame);
  cv::Mat bgr;
  if (frame.format == PixelFormat::kRGB8) {
    cv::cvtColor(image, bgr, cv::COLOR_RGB2BGR);  // PNG viewers expect OpenCV's BGR order
    image = bgr;
  }
  std::vector<unsigned char> png;
  // Fastest zlib level: the files stay lossless, and recording keeps up with the camera.
  if (!cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    return Status(ErrorCode::kIoError, "PNG encoding failed");
  }
  if (!std::isfinite(frame.exposure_us) || !std::isfinite(frame.gain_db)) {
    return Status(ErrorCode::kInvalidArgument,
                  "cannot record a frame whose exposure_us or "
                  "gain_db is not finite (JSON has no NaN)");
  }
  const Json sidecar = {
      {"width", frame.width},
      {"height", frame.height},
      {"pixel_format", std::string(PixelFormatName(frame.format))},
      {"timestamp_ns", frame.timestamp_ns},
      {"sequence", frame.sequence},
      {"device_id", frame.device_id},
      {"complete", frame.complete},
      {"exposure_us", frame.exposure_us},
      {"gain_db", frame.gain_db},
  };
  std::string text;
  try {
    text = sidecar.dump(1) + "\n";           // doubles are written so that they read back exactly
  } catch (const Json::type_error& error) {  // the only string that can fail: not UTF-8
    return Status(
        ErrorCode::kInvalidArgument,
        "cannot record a frame whose device_id is not UTF-8: " + std::string(error.what()));
  }
  // The PNG first, the sidecar last: the sidecar's presence marks the frame as recorded.
  const fs::path base = fs::path(folder) / Stem(index);
  if (Status s = WriteAtomically(base.string() + ".png", std::string(png.begin(), png.end()));
      !s.ok()) {
    return s;
  }
  return WriteAtomically(base.string() + ".json", text);
}

Result<std::vector<std::string>> ListRecordedFrames(const std::string& folder) {
  std::error_code error;
  if (!fs::is_directory(folder, error)) {
    return Status(ErrorCode::kNotFound, "no folder " + folder);
  }
  std::vector<std::string> sidecars;
  for (const auto& entry : fs::directory_iterator(folder, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("frame_", 0) == 0 && entry.path().extension() == ".json") {
      sidecars.push_back(entry.path().string());
    }
  }
  std::sort(sidecars.begin(), sidecars.end());
  return sidecars;
}

Result<Frame> ReadImageFile(const std::string& path) {
  cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty()) return Status(ErrorCode::kIoError, "cannot read image " + path);
  PixelFormat format;
  if (image.type() == CV_8UC1) {
    format = PixelFormat::kMono8;
  } else if (image.type() == CV_16UC1) {
    format = PixelFormat::kMono16;
  } else if (image.type() == CV_8UC3 || image.type() == CV_8UC4) {
    cv::cvtColor(image, image, image.channels() == 4 ? cv::COLOR_BGRA2RGB : cv::COLOR_BGR2RGB);
    format = PixelFormat::kRGB8;
  } else {
    return Status(ErrorCode::kUnsupported, "unsupported image type in " + path);
  }
  Frame frame = AllocateFrame(image.cols, image.rows, format);
  for (int row = 0; row < image.rows; ++row) {
    std::copy_n(image.ptr<std::uint8_t>(row), frame.stride_bytes,
                frame.data + row * frame.stride_bytes);
  }
  return frame;
}

Result<Frame> ReadFrameFiles(const std::string& sidecar_path) {
  std::ifstream in(sidecar_path, std::ios::binary);
  if (!in) return Status(ErrorCode::kIoError, "cannot read " + sidecar_path);
  std::stringstream text;
  text << in.rdbuf();
  Json json;
  try {
    json = Json::parse(text.str());
  } catch (const Json::parse_error& error) {
    return Status(ErrorCode::kIoError, sidecar_path + ": not JSON (" + error.what() + ")");
  }
  if (!json.is_object()) {
    return Status(ErrorCode::kIoError,
                  sidecar_path + ": must be a JSON object, not " + std::string(json.type_name()));
  }
  Sidecar sidecar(json, sidecar_path);
  int width = 0, height = 0;
  std::string format_name;
  if (!sidecar.Get("width", &width, true) || !sidecar.Get("height", &height, true) ||
      !sidecar.Get("pixel_format", &format_name, true)) {
    return sidecar.error();
  }
  const std::optional<PixelFormat> format = ParsePixelFormat(format_name);
  if (!format) {
    return Status(ErrorCode::kIoError,
                  sidecar_path + ": unknown pixel_format \"" + format_name + "\"");
  }
  const std::string png = sidecar_path.substr(0, sidecar_path.size() - 5) + ".png";
  Result<Frame> frame = ReadImageFile(png);
  if (!frame.ok()) return frame;
  // A Bayer mosaic was stored as its raw plane: it reads back as Mono8.
  if (*format == PixelFormat::kBayerRG8 && frame->format == PixelFormat::kMono8) {
    frame->format = PixelFormat::kBayerRG8;
  }
  if (frame->format != *format || frame->width != width || frame->height != height) {
    return Status(ErrorCode::kIoError, png + " does not match its sidecar (size or format)");
  }
  if (!sidecar.Get("timestamp_ns", &frame->timestamp_ns, false) ||
      !sidecar.Get("sequence", &frame->sequence, false) ||
      !sidecar.Get("device_id", &frame->device_id, false) ||
      !sidecar.Get("complete", &frame->complete, false) ||
      !sidecar.Get("exposure_us", &frame->exposure_us, false) ||
      !sidecar.Get("gain_db", &frame->gain_db, false)) {
    return sidecar.error();
  }
  return frame;
}

}  // namespace omnipolar::capture
