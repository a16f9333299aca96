#include "capture/aravis/aravis_backend.h"

#include <arv.h>

#include <optional>
#include <thread>
#include <utility>

#include "capture/aravis/aravis_negotiation.h"
#include "capture/aravis/arv_buffer_pool.h"
#include "capture/aravis/arv_pixel_format.h"
#include "capture/aravis/background_release.h"
#include "capture/aravis/frame_id_unwrapper.h"
#include "capture/aravis/glib_object.h"
#include "capture/aravis/link_watchdog.h"
#include "capture/aravis/stream_session.h"
#include "capture/aravis/stream_socket.h"
#include "capture/frame_queue.h"

namespace omnipolar::capture {
namespace {

std::string OrEmpty(const char* s) { return s != nullptr ? s : ""; }

bool IsDeviceLost(const Status& s) { return s.code() == ErrorCode::kDeviceLost; }

void OnControlLost(ArvDevice* /*device*/, gpointer data) {
  (*static_cast<std::shared_ptr<LinkWatchdog>*>(data))->NoteControlLost();
}

void FreeWatchdogRef(gpointer data, GClosure* /*closure*/) {
  delete static_cast<std::shared_ptr<LinkWatchdog>*>(data);
}

}  // namespace

struct AravisBackend::Impl {
  DeviceUri uri;
  GObjectPtr<ArvCamera> camera;
  bool is_gv = false;
  std::string vendor, model_name, serial;
  std::shared_ptr<LinkWatchdog> watchdog;
  gulong control_lost_handler = 0;
  std::shared_ptr<StreamSession> session;
  StreamStats totals;  // of the sessions since Open
  FrameMetadata metadata;

  // Status of an Aravis call; a timeout means the camera stopped answering.
  Status Check(const GErrorSlot& error, const std::string& what) {
    Status s = error.ToStatus("aravis: " + what);
    if (IsDeviceLost(s) && watchdog) watchdog->NoteUnresponsive();
    return s;
  }

  std::string DeviceId() const { return vendor + "-" + model_name + "-" + serial; }
};

namespace {

void AddStats(const StreamStats& from, StreamStats* to) {
  to->failures += from.failures;
  to->underruns += from.underruns;
  to->dropped += from.dropped;
  to->missing_packets += from.missing_packets;
  to->resent_packets += from.resent_packets;
}

// The camera's limits now. Missing features are left out (the control is absent); a camera
// that stops answering fails the whole read.
Result<AravisLimits> ReadLimits(ArvCamera* camera) {
  AravisLimits limits;
  GErrorSlot e;
  auto lost = [&](const char* what) -> std::optional<Status> {
    Status s = e.ToStatus(std::string("aravis: reading ") + what);
    e.clear();
    if (IsDeviceLost(s)) return s;
    return std::nullopt;
  };

  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, e.out());
  if (auto s = lost("the region")) return *s;
  limits.current_width = w;
  limits.current_height = h;
  arv_camera_get_width_bounds(camera, &limits.width.min, &limits.width.max, e.out());
  if (auto s = lost("the width bounds")) return *s;
  limits.width.increment = arv_camera_get_width_increment(camera, e.out());
  if (auto s = lost("the width increment")) return *s;
  arv_camera_get_height_bounds(camera, &limits.height.min, &limits.height.max, e.out());
  if (auto s = lost("the height bounds")) return *s;
  limits.height.increment = arv_camera_get_height_increment(camera, e.out());
  if (auto s = lost("the height increment")) return *s;
  // Cameras often bound Width by SensorWidth - OffsetX; Configure resets the offsets first.
  limits.width.max += x;
  limits.height.max += y;
  arv_camera_get_sensor_size(camera, &limits.sensor_width, &limits.sensor_height, e.out());
  if (auto s = lost("the sensor size")) return *s;
  if (limits.sensor_width <= 0) limits.sensor_width = limits.width.max;
  if (limits.sensor_height <= 0) limits.sensor_height = limits.height.max;

  const bool offsets = arv_camera_is_region_offset_available(camera, e.out());
  if (auto s = lost("the region offsets")) return *s;
  if (offsets) {
    gint lo = 0, hi = 0;
    arv_camera_get_x_offset_bounds(camera, &lo, &hi, e.out());
    limits.offset_x = {lo, hi, arv_camera_get_x_offset_increment(camera, nullptr)};
    if (auto s = lost("the x offset bounds")) return *s;
    arv_camera_get_y_offset_bounds(camera, &lo, &hi, e.out());
    limits.offset_y = {lo, hi, arv_camera_get_y_offset_increment(camera, nullptr)};
    if (auto s = lost("the y offset bounds")) return *s;
  } else {
    // No offsets: the region is anchored at the top-left corner.
    limits.sensor_width = limits.width.max;
    limits.sensor_height = limits.height.max;
  }

  guint n_values = 0, n_names = 0;
  gint64* values = arv_camera_dup_available_pixel_formats(camera, &n_values, e.out());
  if (auto s = lost("the pixel formats")) {
    g_free(values);
    return *s;
  }
  const char** names = arv_camera_dup_available_pixel_formats_as_strings(camera, &n_names, nullptr);
  for (guint i = 0; i < n_values; ++i) {
    if (std::optional<PixelFormat> f = FromArvPixelFormat(static_cast<ArvPixelFormat>(values[i]))) {
      limits.formats.push_back(*f);
    } else if (names != nullptr && i < n_names && names[i] != nullptr) {
      limits.other_format_names.emplace_back(names[i]);
    }
  }
  g_free(values);
  g_free(names);

  if (arv_camera_is_frame_rate_available(camera, e.out())) {
    DoubleRange r;
    arv_camera_get_frame_rate_bounds(camera, &r.min, &r.max, e.out());
    if (e.ok()) limits.frame_rate_hz = r;
  }
  if (auto s = lost("the frame rate bounds")) return *s;
  if (arv_camera_is_exposure_time_available(camera, e.out())) {
    DoubleRange r;
    arv_camera_get_exposure_time_bounds(camera, &r.min, &r.max, e.out());
    if (e.ok()) limits.exposure_us = r;
  }
  if (auto s = lost("the exposure bounds")) return *s;
  if (arv_camera_is_gain_available(camera, e.out())) {
    DoubleRange r;
    arv_camera_get_gain_bounds(camera, &r.min, &r.max, e.out());
    if (e.ok()) limits.gain_db = r;
  }
  if (auto s = lost("the gain bounds")) return *s;
  limits.software_trigger = arv_camera_is_software_trigger_supported(camera, e.out());
  if (auto s = lost("the trigger sources")) return *s;
  return limits;
}

}  // namespace

AravisBackend::AravisBackend(const DeviceUri& uri)
    : Backend(uri.text), impl_(std::make_unique<Impl>()) {
  impl_->uri = uri;
}

AravisBackend::~AravisBackend() { Close(); }

std::string AravisBackend::model() const {
  if (!impl_->camera) return {};
  return impl_->vendor + " " + impl_->model_name + " (" + impl_->serial + ")";
}

std::string AravisBackend::device_id() const {
  return impl_->camera ? impl_->DeviceId() : std::string();
}

bool AravisBackend::IsZeroCopy(const Frame& frame) const {
  return impl_->session && impl_->session->pool && impl_->session->pool->Contains(frame.data);
}

Result<double> AravisBackend::DeviceFrameRateHz() const {
  ArvCamera* camera = impl_->camera.get();
  if (camera == nullptr) return Status(ErrorCode::kWrongState, "the camera is not open");
  GErrorSlot e;
  const bool available = arv_camera_is_frame_rate_available(camera, e.out());
  e.clear();
  if (!available) return Status(ErrorCode::kUnsupported, "the camera has no frame-rate feature");
  const double rate = arv_camera_get_frame_rate(camera, e.out());
  if (Status s = impl_->Check(e, "reading the frame rate"); !s.ok()) return s;
  return rate;
}

Status AravisBackend::OpenDevice() {
  Impl& d = *impl_;
  GErrorSlot e;
  const std::string& target = d.uri.target;
  ArvCamera* camera = arv_camera_new(target.empty() ? nullptr : target.c_str(), e.out());
  if (camera == nullptr) {
    return Status(ErrorCode::kNotFound,
                  "aravis: no camera '" + (target.empty() ? std::string("(first found)") : target) +
                      "': " + (e.ok() ? std::string("not found") : e.message()));
  }
  d.camera = GObjectPtr<ArvCamera>::Adopt(camera);
  d.is_gv = arv_camera_is_gv_device(camera);
  d.vendor = OrEmpty(arv_camera_get_vendor_name(camera, e.out()));
  d.model_name = OrEmpty(arv_camera_get_model_name(camera, e.out()));
  d.serial = OrEmpty(arv_camera_get_device_serial_number(camera, e.out()));
  if (!e.ok()) {
    Status s = e.ToStatus("aravis: reading the camera's identity");
    d.camera.reset();
    return s;
  }
  if (d.is_gv) {
    // The packet socket never sees loopback traffic and needs CAP_NET_RAW: standard socket.
    arv_camera_gv_set_stream_options(camera, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  }
  d.watchdog = std::make_shared<LinkWatchdog>();
  d.control_lost_handler = g_signal_connect_data(
      arv_camera_get_device(camera), "control-lost", G_CALLBACK(OnControlLost),
      new std::shared_ptr<LinkWatchdog>(d.watchdog), FreeWatchdogRef, GConnectFlags(0));
  d.totals = {};
  d.metadata = {};
  d.metadata.device_id = d.DeviceId();
  return Status::Ok();
}

Negotiation AravisBackend::ValidateConfig(const CaptureConfig& requested) const {
  Result<AravisLimits> limits = ReadLimits(impl_->camera.get());
  if (!limits.ok()) {
    if (impl_->watchdog && IsDeviceLost(limits.status())) impl_->watchdog->NoteUnresponsive();
    Negotiation n;
    n.config = requested;
    n.validity = ConfigValidity::kInvalid;
    n.notes.push_back(limits.status().ToString());
    return n;
  }
  return NegotiateAravisConfig(limits.value(), requested);
}

Status AravisBackend::ApplyConfig(const CaptureConfig& c) {
  Impl& d = *impl_;
  ArvCamera* camera = d.camera.get();
  GErrorSlot e;
  arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, e.out());
  if (Status s = d.Check(e, "setting AcquisitionMode=Continuous"); !s.ok()) return s;
  arv_camera_set_pixel_format(camera, ToArvPixelFormat(c.pixel_format), e.out());
  if (Status s = d.Check(e, "setting the pixel format"); !s.ok()) return s;
  arv_camera_set_region(camera, c.offset_x, c.offset_y, c.width, c.height, e.out());
  if (Status s = d.Check(e, "setting the region"); !s.ok()) return s;

  const bool has_rate = arv_camera_is_frame_rate_available(camera, e.out());
  e.clear();
  if (c.frame_rate_hz > 0.0) {
    arv_camera_set_frame_rate(camera, c.frame_rate_hz, e.out());
    if (Status s = d.Check(e, "setting the frame rate"); !s.ok()) return s;
  } else if (arv_camera_is_feature_available(camera, "AcquisitionFrameRateEnable", nullptr)) {
    arv_camera_set_boolean(camera, "AcquisitionFrameRateEnable", FALSE, e.out());
    if (Status s = d.Check(e, "disabling the frame-rate limit"); !s.ok()) return s;
  } else if (has_rate) {
    // No way to switch the limit off: set it to the highest rate the camera allows.
    double lo = 0.0, hi = 0.0;
    arv_camera_get_frame_rate_bounds(camera, &lo, &hi, e.out());
    if (e.ok()) arv_camera_set_frame_rate(camera, hi, e.out());
    if (Status s = d.Check(e, "setting the highest frame rate"); !s.ok()) return s;
  }

  // After the frame rate: Aravis' frame-rate setter switches the FrameStart trigger off.
  if (c.trigger == TriggerMode::kSoftware) {
    arv_camera_set_trigger(camera, "Software", e.out());
    if (Status s = d.Check(e, "setting the software trigger"); !s.ok()) return s;
  } else {
    arv_camera_clear_triggers(camera, e.out());
    Status s = d.Check(e, "clearing the triggers");
    if (!s.ok() && s.code() != ErrorCode::kUnsupported) return s;
  }

  if (c.exposure_us) {
    if (arv_camera_is_exposure_auto_available(camera, nullptr)) {
      arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, e.out());
      if (Status s = d.Check(e, "switching ExposureAuto off"); !s.ok()) return s;
    }
    arv_camera_set_exposure_time(camera, *c.exposure_us, e.out());
    if (Status s = d.Check(e, "setting the exposure time"); !s.ok()) return s;
  }
  if (c.gain_db) {
    if (arv_camera_is_gain_auto_available(camera, nullptr)) {
      arv_camera_set_gain_auto(camera, ARV_AUTO_OFF, e.out());
      if (Status s = d.Check(e, "switching GainAuto off"); !s.ok()) return s;
    }
    arv_camera_set_gain(camera, *c.gain_db, e.out());
    if (Status s = d.Check(e, "setting the gain"); !s.ok()) return s;
  }

  // Read back what the camera does: the negotiation must hold, and frames carry the values.
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, e.out());
  if (Status s = d.Check(e, "reading the region back"); !s.ok()) return s;
  const ArvPixelFormat format = arv_camera_get_pixel_format(camera, e.out());
  if (Status s = d.Check(e, "reading the pixel format back"); !s.ok()) return s;
  if (x != c.offset_x || y != c.offset_y || w != c.width || h != c.height ||
      format != ToArvPixelFormat(c.pixel_format)) {
    return Status(ErrorCode::kIoError,
                  "aravis: the camera applied region " + std::to_string(w) + "x" +
                      std::to_string(h) + "+" + std::to_string(x) + "+" + std::to_string(y) +
                      " instead of the negotiated " + std::to_string(c.width) + "x" +
                      std::to_string(c.height) + "+" + std::to_string(c.offset_x) + "+" +
                      std::to_string(c.offset_y) + " (or another pixel format)");
  }
  d.metadata.exposure_us = 0.0;
  d.metadata.gain_db = 0.0;
  if (arv_camera_is_exposure_time_available(camera, nullptr)) {
    d.metadata.exposure_us = arv_camera_get_exposure_time(camera, e.out());
    e.clear();
  }
  if (arv_camera_is_gain_available(camera, nullptr)) {
    d.metadata.gain_db = arv_camera_get_gain(camera, e.out());
    e.clear();
  }
  return Status::Ok();
}

Status AravisBackend::StartDevice() {
  Impl& d = *impl_;
  ArvCamera* camera = d.camera.get();
  GErrorSlot e;
  const guint payload = arv_camera_get_payload(camera, e.out());
  if (Status s = d.Check(e, "reading the payload size"); !s.ok()) return s;
  if (payload == 0) return Status(ErrorCode::kIoError, "aravis: the camera reports a payload of 0");
  ArvStream* stream = arv_camera_create_stream(camera, nullptr, nullptr, e.out());
  if (stream == nullptr) return d.Check(e, "creating the stream");

  auto session = std::make_shared<StreamSession>();
  session->stream = GObjectPtr<ArvStream>::Adopt(stream);
  session->device = GObjectPtr<ArvDevice>::Ref(arv_camera_get_device(camera));
  session->is_gv = d.is_gv;
  if (d.is_gv) {
    g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(kSocketBufferBytes), nullptr);
    // Aravis applies that only when the first frame starts: size the socket now (stream_socket.h).
    SetUdpReceiveBufferByPort(arv_gv_stream_get_port(ARV_GV_STREAM(stream)), kSocketBufferBytes);
  }
  const int buffer_count = config().buffer_count;
  session->pool = ArvBufferPool::Create(2 * static_cast<std::size_t>(buffer_count), payload);
  session->pool->Attach(stream);
  session->queue = std::make_unique<FrameQueue>(static_cast<std::size_t>(buffer_count));
  session->watchdog = d.watchdog;
  session->metadata = d.metadata;
  d.watchdog->Start(MonotonicNowNs());

  arv_camera_start_acquisition(camera, e.out());
  if (Status s = d.Check(e, "starting the acquisition"); !s.ok()) {
    session->RequestStop();
    session->Release();
    return s;
  }
  session->pump = std::thread([raw = session.get()] { raw->PumpLoop(); });
  session->prober = std::thread([raw = session.get()] { raw->ProbeLoop(); });
  d.session = std::move(session);
  return Status::Ok();
}

Status AravisBackend::StopDevice() {
  Impl& d = *impl_;
  if (!d.session) return Status::Ok();
  std::shared_ptr<StreamSession> session = std::move(d.session);
  session->RequestStop();
  if (session->pump.joinable()) session->pump.join();
  Status status = Status::Ok();
  if (!d.watchdog->unresponsive()) {
    GErrorSlot e;
    arv_camera_stop_acquisition(d.camera.get(), e.out());
    status = d.Check(e, "stopping the acquisition");
  }
  AddStats(session->Stats(), &d.totals);
  if (d.watchdog->unresponsive()) {
    ReleaseInBackground([session] { session->Release(); });
  } else {
    session->Release();
  }
  return status;
}

void AravisBackend::CloseDevice() {
  Impl& d = *impl_;
  if (d.session) StopDevice();
  if (!d.camera) return;
  g_signal_handler_disconnect(arv_camera_get_device(d.camera.get()), d.control_lost_handler);
  d.control_lost_handler = 0;
  if (d.watchdog && d.watchdog->unresponsive()) {
    // Leaving the control channel waits 2.5 s on a camera that is gone.
    auto camera = std::make_shared<GObjectPtr<ArvCamera>>(std::move(d.camera));
    ReleaseInBackground([camera] { camera->reset(); });
  }
  d.camera.reset();
  d.watchdog.reset();
}

Result<Frame> AravisBackend::WaitDeviceFrame(int timeout_ms) {
  return impl_->session->queue->Pop(timeout_ms);
}

Status AravisBackend::SendTrigger() {
  GErrorSlot e;
  arv_camera_software_trigger(impl_->camera.get(), e.out());
  return impl_->Check(e, "sending the software trigger");
}

StreamStats AravisBackend::DeviceStats() const {
  StreamStats s = impl_->totals;
  if (impl_->session) AddStats(impl_->session->Stats(), &s);
  return s;
}

Result<std::unique_ptr<Backend>> CreateAravisBackend(const DeviceUri& uri) {
  if (uri.scheme != "aravis") {
    return Status(ErrorCode::kInvalidArgument, "not an aravis:// URI: '" + uri.text + "'");
  }
  if (!uri.params.empty()) {
    return Status(ErrorCode::kInvalidArgument, "aravis:// takes no parameters, got '" +
                                                   uri.params.begin()->first + "' in '" + uri.text +
                                                   "'");
  }
  return std::unique_ptr<Backend>(std::make_unique<AravisBackend>(uri));
}

std::vector<DeviceInfo> ListAravisDevices() {
  arv_update_device_list();
  std::vector<DeviceInfo> devices;
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    DeviceInfo info;
    info.uri = "aravis://" + OrEmpty(arv_get_device_id(i));
    info.backend = "aravis";
    info.model = OrEmpty(arv_get_device_vendor(i)) + " " + OrEmpty(arv_get_device_model(i)) + " (" +
                 OrEmpty(arv_get_device_protocol(i)) + " at " + OrEmpty(arv_get_device_address(i)) +
                 ")";
    devices.push_back(std::move(info));
  }
  return devices;
}

}  // namespace omnipolar::capture
