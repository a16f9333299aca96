#include "capture/v4l2/v4l2_backend.h"

#include <linux/videodev2.h>

#include <cerrno>
#include <optional>

#include "capture/v4l2/v4l2_listing.h"
#include "capture/v4l2/v4l2_negotiation.h"
#include "capture/v4l2/v4l2_streaming.h"

namespace omnipolar::capture {

// The backend's state: the device, what Open read of it (v4l2_negotiation.h), what Configure set,
// and the stream (v4l2_streaming.h).
struct V4l2Backend::Impl {
  Impl(std::string uri_text, V4l2Options options_in, V4l2Opener opener_in)
      : uri(std::move(uri_text)),
        options(std::move(options_in)),
        opener(std::move(opener_in)),
        stream(uri, options.path) {}

  std::string uri;
  V4l2Options options;
  V4l2Opener opener;
  std::unique_ptr<V4l2Device> dev;

  // Known after Open.
  std::string card, driver;
  V4l2Modes modes;

  // Known after Configure.
  bool applied = false;
  V4l2Format format;

  V4l2Stream stream;
};

V4l2Backend::V4l2Backend(std::string uri, V4l2Options options, V4l2Opener opener)
    : Backend(uri),
      impl_(std::make_unique<Impl>(std::move(uri), std::move(options), std::move(opener))) {}

V4l2Backend::~V4l2Backend() { Close(); }

std::string V4l2Backend::model() const {
  if (impl_->card.empty()) return {};
  return impl_->card + " (" + impl_->driver + ")";
}

Status V4l2Backend::OpenDevice() {
  Impl& m = *impl_;
  Result<std::unique_ptr<V4l2Device>> dev = m.opener(m.options.path);
  if (!dev.ok()) return dev.status();
  std::unique_ptr<V4l2Device> d = std::move(dev.value());

  v4l2_capability cap{};
  if (const int e = d->Ioctl(VIDIOC_QUERYCAP, &cap); e != 0) {
    if (e == ENOTTY || e == EINVAL) {
      return Status(ErrorCode::kUnsupported, m.options.path + " is not a V4L2 device");
    }
    return V4l2IoctlStatus(VIDIOC_QUERYCAP, e);
  }
  if (std::string problem = V4l2CaptureProblem(cap); !problem.empty()) {
    return Status(ErrorCode::kUnsupported, m.options.path + " " + problem);
  }
  Result<V4l2Modes> modes = V4l2Modes::Read(*d, m.options.fourcc);
  if (!modes.ok()) return modes.status();

  m.card = V4l2Text(cap.card, sizeof cap.card);
  m.driver = V4l2Text(cap.driver, sizeof cap.driver);
  m.modes = std::move(modes.value());
  m.applied = false;
  m.dev = std::move(d);
  m.stream.set_device(m.dev.get());
  return Status::Ok();
}

Negotiation V4l2Backend::ValidateConfig(const CaptureConfig& requested) const {
  V4l2Plan plan;
  return impl_->modes.Plan(*impl_->dev, requested, &plan);
}

Status V4l2Backend::ApplyConfig(const CaptureConfig& negotiated) {
  Impl& m = *impl_;
  V4l2Plan plan;
  const Negotiation n = m.modes.Plan(*m.dev, negotiated, &plan);
  if (n.validity == ConfigValidity::kInvalid) {
    return Status(ErrorCode::kIoError,
                  "the device no longer accepts the negotiated "
                  "configuration: " +
                      (n.notes.empty() ? "" : n.notes[0]));
  }
  m.applied = false;
  Result<V4l2Format> format = m.modes.Apply(*m.dev, plan, n.config);
  if (!format.ok()) return format.status();
  m.format = format.value();
  m.applied = true;
  return Status::Ok();
}

Status V4l2Backend::StartDevice() {
  if (!impl_->applied) {
    return Status(ErrorCode::kWrongState,
                  "the last Configure failed after changing the device: Configure again");
  }
  return impl_->stream.Start(impl_->format, config().buffer_count);
}

Status V4l2Backend::StopDevice() { return impl_->stream.Stop(); }

void V4l2Backend::CloseDevice() {
  if (!impl_->dev) return;
  impl_->stream.ReleaseBuffers();
  impl_->stream.set_device(nullptr);
  impl_->dev.reset();
  impl_->applied = false;
}

Result<Frame> V4l2Backend::WaitDeviceFrame(int timeout_ms) {
  return impl_->stream.Wait(timeout_ms);
}

StreamStats V4l2Backend::DeviceStats() const {
  StreamStats s;
  s.failures = impl_->stream.failures();
  s.underruns = impl_->stream.underruns();
  return s;
}

Result<V4l2Options> V4l2OptionsFromUri(const DeviceUri& uri) {
  V4l2Options options;
  if (uri.target.empty() || uri.target[0] != '/') {
    return Status(ErrorCode::kInvalidArgument,
                  "a v4l2 URI names the device node: v4l2:///dev/videoN, got '" + uri.text + "'");
  }
  options.path = uri.target;
  for (const auto& [key, value] : uri.params) {
    if (key != "fourcc") {
      return Status(ErrorCode::kInvalidArgument,
                    "unknown v4l2 URI parameter '" + key + "' (known: fourcc)");
    }
    if (value.size() != 4) {
      return Status(ErrorCode::kInvalidArgument,
                    "fourcc must be four characters (GREY, YUYV, MJPG), got '" + value + "'");
    }
    options.fourcc = v4l2_fourcc(value[0], value[1], value[2], value[3]);
  }
  return options;
}

Result<std::unique_ptr<Backend>> CreateV4l2Backend(const DeviceUri& uri) {
  Result<V4l2Options> options = V4l2OptionsFromUri(uri);
  if (!options.ok()) return options.status();
  return std::unique_ptr<Backend>(
      new V4l2Backend(uri.text, std::move(options.value()), OpenSystemV4l2Device));
}

}  // namespace omnipolar::capture
