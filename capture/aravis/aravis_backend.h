// aravis://<id-or-ip>: GigE Vision (and USB3 Vision, where Aravis sees one) cameras through
// libaravis 0.8.
//
// URI: aravis://127.0.0.1 (an IP address), aravis://Aravis-Fake-GV01 (an Aravis device id, as
// ListAravisDevices() names it), or aravis:// (the first camera Aravis finds). No parameters.
//
// What it does:
// - Configuration is negotiated against the camera's GenICam limits read when Validate/Configure
//   is called (aravis_negotiation.h): region within the sensor and its increments, the pixel
//   formats the camera offers among Mono8, Mono16, RGB8, BayerRG8, frame rate (0 = as fast as
//   the camera goes), exposure, gain, trigger free-run or software.
// - GigE Vision streams use the standard UDP socket (the packet socket is disabled: it sees no
//   traffic on loopback and needs privileges elsewhere) with its receive buffer FIXED at
//   kSocketBufferBytes (4 MiB): Aravis' default buffer loses nearly every 1 MiB frame.
// - Buffer pool: 2 x buffer_count frame buffers; frames wait in a FrameQueue of buffer_count
//   (the oldest is dropped when the reader falls behind, counted in stats().dropped).
// - Pixels are not copied: a Frame's buffer is the memory Aravis wrote the frame into, lent to
//   the reader and given back to the stream when the last copy of Frame::buffer is dropped
//   (arv_buffer_pool.h). The one copy between the socket and Frame::data is Aravis' own, from
//   each packet into the buffer. A reader that keeps frames keeps the camera's buffers: hold at
//   most buffer_count of them, or the camera underruns (stats().underruns). Frame::buffer is the
//   whole buffer (size() = the camera's payload, which may exceed size_bytes()): read the pixels
//   through data, stride_bytes and height.
// - Frames: timestamp_ns is CLOCK_MONOTONIC at the host's reception of the frame's first packet
//   (Aravis' system timestamp, converted from CLOCK_REALTIME), i.e. the camera's start of
//   transmission plus the network latency; the camera's own timestamp counts in its clock, which
//   is not synchronised with the host's, and is not used. sequence counts frames from 0
//   from the camera's frame ids (16-bit ids unwrapped, frame_id_unwrapper.h), so a gap is a lost
//   frame; device_id is "<vendor>-<model>-<serial>"; exposure_us / gain_db as read back from the
//   camera after Configure. Frames Aravis did not complete (missing packets, timeouts, size
//   mismatch) are never delivered: they are counted in stats().failures, once per frame (Aravis
//   sometimes closes one frame twice as failed).
// - stats() merges Aravis' stream statistics: underruns, missing_packets, resent_packets; and the
//   backend's failures and dropped. Counters add up from Open to Close.
//
// Device loss: WaitFrame returns kDeviceLost within 2 s of the camera's last frame or control
// answer (link_watchdog.h: Aravis' control-lost signal, or 1.5 s of silence on both the stream and
// the control channel). The backend is then closed; Open() again when the camera is back. The
// dead device's Aravis objects are released on a background thread (background_release.h), since
// each of Aravis' farewell commands waits 2.5 s for an answer that will not come. Loss is watched
// only while streaming: a camera that goes away while open or configured is noticed by the next
// call that talks to it (kDeviceLost after Aravis' 2.5 s GVCP timeout; a Close() after that
// returns at once), while a Close() that comes first waits for Aravis' farewell to it (a few
// seconds, bounded by Aravis' timeouts).
// Failure modes: Open() -> kNotFound (no such camera; ~2.5 s for an IP nobody answers on, ~1 s
// for an id discovery does not find); Configure() -> kInvalidArgument with the reasons, or
// kIoError when the camera applies something else than negotiated; any call -> kDeviceLost when
// the camera stops answering.
//
// Threading: the Backend owner thread calls everything. Internally one thread takes finished
// buffers from the Aravis stream and queues frames, another probes the control channel when the
// stream is quiet; Aravis runs its own stream and heartbeat threads. No user code runs on them.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"
#include "capture/device_uri.h"

namespace omnipolar::capture {

class AravisBackend : public Backend {
 public:
  static constexpr int kSocketBufferBytes = 4 * 1024 * 1024;

  explicit AravisBackend(const DeviceUri& uri);
  ~AravisBackend() override;
  std::string backend_name() const override { return "aravis"; }
  std::string model() const override;  // "<vendor> <model> (<serial>)", once open
  std::string device_id() const;       // "<vendor>-<model>-<serial>", once open

  // Whether this frame's pixels are the memory Aravis wrote (no copy by this backend). For the
  // benchmark's copies-per-frame figure; false for a frame of another backend.
  bool IsZeroCopy(const Frame& frame) const;

  // The frame rate the device holds now, read back from it (AcquisitionFrameRate): what a
  // configuration really set, which host timestamps only estimate. kWrongState before Open,
  // kUnsupported for a camera without the feature.
  Result<double> DeviceFrameRateHz() const;

 protected:
  Status OpenDevice() override;
  Negotiation ValidateConfig(const CaptureConfig& requested) const override;
  Status ApplyConfig(const CaptureConfig& negotiated) override;
  Status StartDevice() override;
  Status StopDevice() override;
  void CloseDevice() override;
  Result<Frame> WaitDeviceFrame(int timeout_ms) override;
  Status SendTrigger() override;
  StreamStats DeviceStats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

Result<std::unique_ptr<Backend>> CreateAravisBackend(const DeviceUri& uri);
// The cameras Aravis discovers now (GigE Vision discovery on every interface, USB3 Vision), as
// aravis://<device id>. Takes about as long as Aravis' discovery timeout (~1 s on GigE Vision).
std::vector<DeviceInfo> ListAravisDevices();

}  // namespace omnipolar::capture
