// Python bindings of capture/: omnipolar._core.capture. Devices are opened by URI; frames reach
// Python through next_frame() (the GIL is released while it waits) with their pixels as a numpy
// view of the frame's own buffer (no copy). Errors: CaptureError(OSError), DeviceLost and
// CaptureTimeout (both CaptureError); a bad argument or configuration is a ValueError.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <stdexcept>

#include "arrays.h"
#include "capture/backends.h"
#include "capture/replay/frame_files.h"
#include "capture/sim/scene.h"
#include "capture/sim/sim_backend.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;
using capture::Backend;
using capture::CaptureConfig;
using capture::ErrorCode;
using capture::Frame;
using capture::Status;

// Distinct C++ types (not a hierarchy) so that each maps to exactly one Python exception.
struct CaptureErrorException : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct DeviceLostException : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct CaptureTimeoutException : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void ThrowIfFailed(const Status& status) {
  if (status.ok()) return;
  switch (status.code()) {
    case ErrorCode::kTimeout:
      throw CaptureTimeoutException(status.message());
    case ErrorCode::kDeviceLost:
      throw DeviceLostException(status.message());
    case ErrorCode::kInvalidArgument:
      throw std::invalid_argument(status.message());
    default:
      throw CaptureErrorException(status.ToString());
  }
}

template <typename T>
T Take(capture::Result<T> result) {
  ThrowIfFailed(result.status());
  return std::move(result.value());
}

nb::dict ConfigDict(const CaptureConfig& c) {
  nb::dict d;
  d["width"] = c.width;
  d["height"] = c.height;
  d["offset_x"] = c.offset_x;
  d["offset_y"] = c.offset_y;
  d["pixel_format"] = std::string(capture::PixelFormatName(c.pixel_format));
  d["frame_rate_hz"] = c.frame_rate_hz;
  d["exposure_us"] = c.exposure_us ? nb::cast(*c.exposure_us) : nb::none();
  d["gain_db"] = c.gain_db ? nb::cast(*c.gain_db) : nb::none();
  d["trigger"] = std::string(capture::TriggerModeName(c.trigger));
  d["buffer_count"] = c.buffer_count;
  return d;
}

// The keyword arguments of open() as a configuration; unknown keys are an error.
CaptureConfig ConfigFromKwargs(const nb::kwargs& kwargs) {
  CaptureConfig c;
  for (auto [key_handle, value] : kwargs) {
    const std::string key = nb::cast<std::string>(key_handle);
    if (key == "width")
      c.width = nb::cast<int>(value);
    else if (key == "height")
      c.height = nb::cast<int>(value);
    else if (key == "offset_x")
      c.offset_x = nb::cast<int>(value);
    else if (key == "offset_y")
      c.offset_y = nb::cast<int>(value);
    else if (key == "frame_rate_hz")
      c.frame_rate_hz = nb::cast<double>(value);
    else if (key == "exposure_us")
      c.exposure_us = nb::cast<double>(value);
    else if (key == "gain_db")
      c.gain_db = nb::cast<double>(value);
    else if (key == "buffer_count")
      c.buffer_count = nb::cast<int>(value);
    else if (key == "pixel_format") {
      const std::string name = nb::cast<std::string>(value);
      const auto format = capture::ParsePixelFormat(name);
      if (!format) {
        throw std::invalid_argument("pixel_format must be Mono8, Mono16, RGB8 or BayerRG8, got '" +
                                    name + "'");
      }
      c.pixel_format = *format;
    } else if (key == "trigger") {
      const std::string mode = nb::cast<std::string>(value);
      if (mode == "software")
        c.trigger = capture::TriggerMode::kSoftware;
      else if (mode == "free-run")
        c.trigger = capture::TriggerMode::kFreeRun;
      else
        throw std::invalid_argument("trigger must be 'free-run' or 'software', got '" + mode + "'");
    } else {
      throw std::invalid_argument(
          "unknown capture setting '" + key +
          "' (known: width, height, offset_x, offset_y, pixel_format, frame_rate_hz, "
          "exposure_us, gain_db, trigger, buffer_count; sim also camera, pose)");
    }
  }
  return c;
}

// The pixels of a frame as a numpy view that keeps the frame's buffer alive.
nb::object PixelArray(const Frame& frame) {
  auto* owner = new std::shared_ptr<std::vector<std::uint8_t>>(frame.buffer);
  nb::capsule capsule(owner, [](void* p) noexcept {
    delete static_cast<std::shared_ptr<std::vector<std::uint8_t>>*>(p);
  });
  const int channels = capture::Channels(frame.format);
  const int bpp = capture::BytesPerPixel(frame.format);
  const size_t item = frame.format == capture::PixelFormat::kMono16 ? 2 : 1;
  std::vector<size_t> shape = {static_cast<size_t>(frame.height), static_cast<size_t>(frame.width)};
  std::vector<int64_t> strides = {static_cast<int64_t>(frame.stride_bytes / item),
                                  static_cast<int64_t>(bpp / item)};
  if (channels == 3) {
    shape.push_back(3);
    strides.push_back(1);
  }
  if (item == 2) {
    return nb::cast(nb::ndarray<nb::numpy, std::uint16_t>(frame.data, shape.size(), shape.data(),
                                                          capsule, strides.data()));
  }
  return nb::cast(nb::ndarray<nb::numpy, std::uint8_t>(frame.data, shape.size(), shape.data(),
                                                       capsule, strides.data()));
}

class Device {
 public:
  Device(std::unique_ptr<Backend> backend, capture::Negotiation negotiation)
      : backend_(std::move(backend)), negotiation_(std::move(negotiation)) {}

  Backend& backend() {
    if (!backend_) throw CaptureErrorException("the device is closed");
    return *backend_;
  }

  nb::dict config() {
    nb::dict d = ConfigDict(backend().config());
    d["validity"] = std::string(capture::ConfigValidityName(negotiation_.validity));
    d["notes"] = negotiation_.notes;
    return d;
  }

  Frame NextFrame(int timeout_ms) {
    Backend& b = backend();
    capture::Result<Frame> frame = Status(ErrorCode::kIoError, "not waited");
    {
      nb::gil_scoped_release release;
      frame = b.WaitFrame(timeout_ms);
    }
    return Take(std::move(frame));
  }

  nb::dict Stats() {
    const capture::StreamStats s = backend().stats();
    nb::dict d;
    d["completed"] = s.completed;
    d["failures"] = s.failures;
    d["underruns"] = s.underruns;
    d["dropped"] = s.dropped;
    d["missing_packets"] = s.missing_packets;
    d["resent_packets"] = s.resent_packets;
    d["timeouts"] = s.timeouts;
    return d;
  }

  void SetPose(nb::handle R, nb::handle t) {
    auto* sim = dynamic_cast<capture::SimBackend*>(&backend());
    if (!sim) throw std::invalid_argument("set_pose is for sim:// cameras only");
    const Status s = sim->SetPose(AsMatrix3(R, "R"), AsVector3(t, "t"));
    if (!s.ok()) throw std::invalid_argument(s.message());
  }

  // The pose a sim frame was rendered at (frames are rendered ahead of their timestamps, so a
  // frame stamped after set_pose may still show the old pose); None when no longer known.
  nb::object FramePose(std::uint64_t sequence) {
    auto* sim = dynamic_cast<capture::SimBackend*>(&backend());
    if (!sim) throw std::invalid_argument("frame_pose is for sim:// cameras only");
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    if (!sim->FramePose(sequence, &R, &t)) return nb::none();
    return nb::make_tuple(MatrixToNumpy(R), ToNumpy(t, {3}));
  }

  // What a sim frame was made by: its pose and the true camera (sim_truth.h), for tests that
  // compare an estimate with the truth; None when the frame is no longer known.
  nb::object FrameMeta(std::uint64_t sequence) {
    auto* sim = dynamic_cast<capture::SimBackend*>(&backend());
    if (!sim) throw std::invalid_argument("frame_meta is for sim:// cameras only");
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    if (!sim->FramePose(sequence, &R, &t)) return nb::none();
    const capture::SimOptions& o = sim->options();
    const capture::SimTruth& truth = o.truth;
    const Camera& camera = capture::TrueBaseCamera(truth, *o.camera);
    nb::dict meta;
    meta["R"] = MatrixToNumpy(R);
    meta["t"] = ToNumpy(t, {3});
    meta["exact"] = truth.exact();
    meta["offset_mm"] = ToNumpy(truth.offset_mm, {3});
    meta["tilt_deg"] = ToNumpy(Eigen::Vector2d(truth.tilt_rad * (180.0 / M_PI)), {2});
    const RadTan lens = capture::TrueDistortion(truth, camera);
    meta["distortion"] = ToNumpy(std::vector<double>(lens.begin(), lens.end()), {4});
    meta["camera_radius_mm"] =
        truth.camera_radius_mm > 0.0
            ? truth.camera_radius_mm
            : (camera.model() == ModelId::kHyperbolic || camera.model() == ModelId::kElliptic
                   ? capture::DefaultCameraRadiusMm(camera)
                   : 0.0);
    meta["camera_file"] = truth.camera_file;
    nb::dict cam;
    cam["model"] = std::string(camera.model_name());
    cam["params"] = camera.mirror_params();
    cam["K"] = MatrixToNumpy(camera.K());
    cam["Rc"] = MatrixToNumpy(camera.Rc());
    cam["rim_radius_mm"] =
        camera.rim_radius() < kNoRim ? nb::cast(camera.rim_radius()) : nb::none();
    meta["camera"] = cam;
    return meta;
  }

  void Close() {
    if (!backend_) return;
    Status s;
    {
      nb::gil_scoped_release release;
      s = backend_->Close();
    }
    backend_.reset();
    ThrowIfFailed(s);
  }

  bool closed() const { return !backend_; }

 private:
  std::unique_ptr<Backend> backend_;
  capture::Negotiation negotiation_;
};

Device OpenDevice(const std::string& uri_text, nb::object camera, nb::object pose,
                  const nb::kwargs& kwargs) {
  const CaptureConfig requested = ConfigFromKwargs(kwargs);
  const capture::DeviceUri uri = Take(capture::ParseDeviceUri(uri_text));
  std::unique_ptr<Backend> backend;
  if (uri.scheme == "sim") {
    capture::SimOptions options = Take(capture::SimOptionsFromUri(uri));
    if (!camera.is_none())
      options.camera = std::make_shared<Camera>(nb::cast<const Camera&>(camera));
    if (!pose.is_none()) {
      if (!nb::isinstance<nb::tuple>(pose) || nb::len(pose) != 2) {
        throw std::invalid_argument("pose must be a tuple (R, t): X_camera = R (X_world - t)");
      }
      options.R = AsMatrix3(pose[0], "pose R");
      CheckRotation(options.R, "pose R");
      options.t = AsVector3(pose[1], "pose t");
    }
    // A camera of the caller's comes with the image size its K was made for; the default
    // camera's size is fixed, and a different request is negotiated (adjusted with a note).
    if (!camera.is_none()) {
      if (requested.width > 0) options.width = requested.width;
      if (requested.height > 0) options.height = requested.height;
    }
    backend = std::make_unique<capture::SimBackend>(uri.text, std::move(options));
  } else {
    if (!camera.is_none() || !pose.is_none()) {
      throw std::invalid_argument("camera and pose are for sim:// only, not " + uri.scheme + "://");
    }
    backend = Take(capture::CreateBackend(uri_text));
  }
  capture::Negotiation negotiation;
  {
    nb::gil_scoped_release release;
    Status s = backend->Open();
    if (s.ok()) {
      capture::Result<capture::Negotiation> n = backend->Configure(requested);
      s = n.status();
      if (s.ok()) {
        negotiation = n.value();
        s = backend->Start();
      }
    }
    if (!s.ok()) {
      backend->Close();
      nb::gil_scoped_acquire acquire;
      ThrowIfFailed(s);
    }
  }
  return Device(std::move(backend), std::move(negotiation));
}

}  // namespace

void BindCapture(nb::module_& parent) {
  nb::module_ m = parent.def_submodule("capture", "Capture backends behind one interface.");
  nb::exception<CaptureErrorException> capture_error(m, "CaptureError", PyExc_OSError);
  nb::exception<DeviceLostException>(m, "DeviceLost", capture_error);
  nb::exception<CaptureTimeoutException>(m, "CaptureTimeout", capture_error);

  nb::class_<Frame>(m, "Frame", "A captured frame; .array views its pixels without a copy.")
      .def_ro("width", &Frame::width)
      .def_ro("height", &Frame::height)
      .def_prop_ro("pixel_format",
                   [](const Frame& f) { return std::string(capture::PixelFormatName(f.format)); })
      .def_ro("timestamp_ns", &Frame::timestamp_ns, "CLOCK_MONOTONIC, ns")
      .def_ro("sequence", &Frame::sequence)
      .def_ro("device_id", &Frame::device_id)
      .def_ro("complete", &Frame::complete)
      .def_ro("exposure_us", &Frame::exposure_us)
      .def_ro("gain_db", &Frame::gain_db)
      .def_prop_ro("array", &PixelArray,
                   "(H, W) uint8/uint16 or (H, W, 3) uint8 numpy view of the pixels")
      .def("__repr__", [](const Frame& f) {
        return "<Frame " + std::to_string(f.width) + "x" + std::to_string(f.height) + " " +
               std::string(capture::PixelFormatName(f.format)) + " #" + std::to_string(f.sequence) +
               (f.complete ? "" : " incomplete") + ">";
      });

  nb::class_<Device>(m, "Device", "An open, streaming capture device (a context manager).")
      .def_prop_ro("config", &Device::config,
                   "the negotiated configuration, with 'validity' and 'notes'")
      .def("next_frame", &Device::NextFrame, "timeout_ms"_a = 1000,
           "The next frame; raises CaptureTimeout, or DeviceLost (the device is then closed).")
      .def(
          "trigger", [](Device& d) { ThrowIfFailed(d.backend().Trigger()); },
          "Software trigger: one frame (trigger='software' only).")
      .def("stats", &Device::Stats)
      .def("set_pose", &Device::SetPose, "R"_a, "t"_a,
           "sim:// only: move the camera; X_camera = R (X_world - t), t in mm.")
      .def("frame_pose", &Device::FramePose, "sequence"_a,
           "sim:// only: (R, t) the frame with this sequence number was rendered at, or None "
           "when it is older than the last 256 frames.")
      .def("frame_meta", &Device::FrameMeta, "sequence"_a,
           "sim:// only: what the frame was made by, a dict: R, t (its pose), exact, offset_mm, "
           "tilt_deg, distortion, camera_radius_mm, camera_file and camera (the true camera: "
           "model, params, K, Rc, rim_radius_mm); None when older than the last 256 frames.")
      .def_prop_ro("uri", [](Device& d) { return d.backend().uri(); })
      .def_prop_ro("backend", [](Device& d) { return d.backend().backend_name(); })
      .def_prop_ro("model", [](Device& d) { return d.backend().model(); })
      .def_prop_ro("state",
                   [](Device& d) {
                     return d.closed() ? std::string("closed")
                                       : std::string(capture::DeviceStateName(d.backend().state()));
                   })
      .def("close", &Device::Close)
      .def(
          "__enter__", [](Device& d) -> Device& { return d; }, nb::rv_policy::reference)
      .def("__exit__", [](Device& d, nb::args) { d.Close(); });

  m.def("open", &OpenDevice, "uri"_a, "camera"_a = nb::none(), "pose"_a = nb::none(), "config"_a,
        "Opens, configures and starts the device named by uri (sim://, aravis://<id-or-ip>, "
        "v4l2:///dev/videoN, libcamera://<id>, replay://<folder>). Settings: width, height, "
        "offset_x, offset_y, pixel_format, frame_rate_hz, exposure_us, gain_db, trigger, "
        "buffer_count; sim:// also takes camera (a geometry camera) and pose (R, t).");

  m.def(
      "devices",
      [] {
        nb::list out;
        for (const capture::DeviceInfo& info : capture::ListDevices()) {
          nb::dict d;
          d["uri"] = info.uri;
          d["backend"] = info.backend;
          d["model"] = info.model;
          out.append(d);
        }
        return out;
      },
      "The devices every compiled backend sees now: [{'uri', 'backend', 'model'}, ...].");

  m.def(
      "backends",
      [] {
        nb::list out;
        for (const capture::BackendEntry& entry : capture::CompiledBackends()) {
          out.append(nb::make_tuple(std::string(entry.scheme), std::string(entry.description)));
        }
        return out;
      },
      "The compiled backends: [(scheme, description), ...].");

  m.def(
      "sim_boards",
      [](const std::string& kind) {
        if (kind != "room" && kind != "corridor") {
          throw std::invalid_argument("scene must be 'room' or 'corridor', got '" + kind + "'");
        }
        const capture::Scene scene(
            kind == "room" ? capture::SceneKind::kRoom : capture::SceneKind::kCorridor, 0);
        nb::list out;
        for (const capture::Checkerboard& b : scene.boards()) {
          const Eigen::Vector3d origin = scene.BoardCorner(b, 0, 0);
          nb::dict board;
          board["face"] = static_cast<int>(b.face);
          board["origin_mm"] = ToNumpy(origin, {3});
          board["axis_a"] =
              ToNumpy(Eigen::Vector3d(scene.BoardCorner(b, 1, 0) - origin) / b.square_mm, {3});
          board["axis_b"] =
              ToNumpy(Eigen::Vector3d(scene.BoardCorner(b, 0, 1) - origin) / b.square_mm, {3});
          board["squares"] = nb::make_tuple(b.squares_a, b.squares_b);
          board["square_mm"] = b.square_mm;
          out.append(board);
        }
        return out;
      },
      "scene"_a = "room",
      "The sim's checkerboards (capture/sim/scene.h), world frame: face, origin_mm (the corner "
      "of smallest (a, b)), axis_a and axis_b (unit), squares (along a, along b), square_mm.");

  m.def(
      "save_frame",
      [](const Frame& frame, const std::string& folder, std::uint64_t index) {
        Status s;
        {
          nb::gil_scoped_release release;
          s = capture::WriteFrameFiles(frame, folder, index);
        }
        ThrowIfFailed(s);
      },
      "frame"_a, "folder"_a, "index"_a,
      "Writes frame_<index>.png (lossless) and frame_<index>.json into folder, atomically; "
      "replay://folder reads them back bit-exact.");
}

}  // namespace omnipolar::python
