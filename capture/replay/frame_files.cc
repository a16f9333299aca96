#include "capture/replay/frame_files.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace omnipolar::capture {
namespace {

namespace fs = std::filesystem;

std::string Stem(std::uint64_t index) {
  std::ostringstream out;
  out << "frame_" << std::setw(6) << std::setfill('0') << index;
  return out.str();
}

// The JSON written here is one flat object of numbers, strings and booleans; the reader takes
// exactly that and says what it could not read.
std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out + "\"";
}

Result<std::map<std::string, std::string>> ParseFlatJson(const std::string& text) {
  std::map<std::string, std::string> values;
  size_t i = text.find('{');
  const auto fail = [&](const std::string& why) {
    return Status(ErrorCode::kIoError,
                  "sidecar is not the flat JSON object omnipolar writes: " + why);
  };
  if (i == std::string::npos) return fail("no '{'");
  ++i;
  const auto skip = [&] {
    while (i < text.size() && std::isspace(text[i])) ++i;
  };
  const auto read_string = [&](std::string* out) {
    if (text[i] != '"') return false;
    for (++i; i < text.size() && text[i] != '"'; ++i) {
      if (text[i] == '\\' && i + 1 < text.size()) ++i;
      *out += text[i];
    }
    ++i;
    return i <= text.size();
  };
  while (true) {
    skip();
    if (i < text.size() && text[i] == '}') break;
    std::string key, value;
    if (i >= text.size() || !read_string(&key)) return fail("expected a key");
    skip();
    if (i >= text.size() || text[i++] != ':') return fail("expected ':' after " + key);
    skip();
    if (i < text.size() && text[i] == '"') {
      if (!read_string(&value)) return fail("unterminated string for " + key);
    } else {
      while (i < text.size() && text[i] != ',' && text[i] != '}' && !std::isspace(text[i])) {
        value += text[i++];
      }
    }
    values[key] = value;
    skip();
    if (i < text.size() && text[i] == ',') ++i;
  }
  return values;
}

Status WriteAtomically(const fs::path& path, const std::string& bytes) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) return Status(ErrorCode::kIoError, "cannot write " + tmp.string());
  }
  std::error_code error;
  fs::rename(tmp, path, error);
  if (error)
    return Status(ErrorCode::kIoError,
                  "cannot rename to " + path.string() + ": " + error.message());
  return Status::Ok();
}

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
  const fs::path base = fs::path(folder) / Stem(index);
  if (Status s = WriteAtomically(base.string() + ".png", std::string(png.begin(), png.end()));
      !s.ok()) {
    return s;
  }
  std::ostringstream json;
  json << std::setprecision(17) << "{\"width\": " << frame.width << ", \"height\": " << frame.height
       << ", \"pixel_format\": " << Quote(std::string(PixelFormatName(frame.format)))
       << ", \"timestamp_ns\": " << frame.timestamp_ns << ", \"sequence\": " << frame.sequence
       << ", \"device_id\": " << Quote(frame.device_id)
       << ", \"complete\": " << (frame.complete ? "true" : "false")
       << ", \"exposure_us\": " << frame.exposure_us << ", \"gain_db\": " << frame.gain_db << "}\n";
  // The sidecar last: its presence is what marks the frame as recorded.
  return WriteAtomically(base.string() + ".json", json.str());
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
  std::ifstream in(sidecar_path);
  if (!in) return Status(ErrorCode::kIoError, "cannot read " + sidecar_path);
  std::stringstream text;
  text << in.rdbuf();
  Result<std::map<std::string, std::string>> meta = ParseFlatJson(text.str());
  if (!meta.ok())
    return Status(meta.status().code(), sidecar_path + ": " + meta.status().message());
  const auto get = [&](const char* key) -> const std::string* {
    auto it = meta->find(key);
    return it == meta->end() ? nullptr : &it->second;
  };
  const std::string* format_name = get("pixel_format");
  const auto format = format_name ? ParsePixelFormat(*format_name) : std::nullopt;
  if (!format || !get("width") || !get("height")) {
    return Status(ErrorCode::kIoError, sidecar_path + ": needs width, height and pixel_format");
  }
  const std::string png = sidecar_path.substr(0, sidecar_path.size() - 5) + ".png";
  Result<Frame> frame = ReadImageFile(png);
  if (!frame.ok()) return frame;
  // A Bayer mosaic was stored as its raw plane: it reads back as Mono8.
  if (*format == PixelFormat::kBayerRG8 && frame->format == PixelFormat::kMono8) {
    frame->format = PixelFormat::kBayerRG8;
  }
  if (frame->format != *format || frame->width != std::stoi(*get("width")) ||
      frame->height != std::stoi(*get("height"))) {
    return Status(ErrorCode::kIoError, png + " does not match its sidecar (size or format)");
  }
  try {
    if (const auto* v = get("timestamp_ns")) frame->timestamp_ns = std::stoll(*v);
    if (const auto* v = get("sequence")) frame->sequence = std::stoull(*v);
    if (const auto* v = get("exposure_us")) frame->exposure_us = std::stod(*v);
    if (const auto* v = get("gain_db")) frame->gain_db = std::stod(*v);
  } catch (const std::exception&) {
    return Status(ErrorCode::kIoError, sidecar_path + ": a number field is not a number");
  }
  if (const auto* v = get("device_id")) frame->device_id = *v;
  if (const auto* v = get("complete")) frame->complete = *v == "true";
  return frame;
}

}  // namespace omnipolar::capture
