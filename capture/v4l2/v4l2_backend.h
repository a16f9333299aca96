// v4l2:///dev/videoN: USB (UVC) and other Video4Linux2 capture devices, mmap streaming.
//
// URI: v4l2:///dev/video0[?fourcc=GREY|YUYV|MJPG]. The target is the device node (an absolute
// path). `fourcc` forces the device format; by default the backend picks, from what the device
// enumerates (VIDIOC_ENUM_FMT): for Mono8 GREY, then YUYV, then MJPG; for RGB8 YUYV, then MJPG.
//
// Negotiation (Validate / Configure): the request is tried with VIDIOC_TRY_FMT, so Validate
// changes nothing on the device; the driver's answer decides: the same size and format -> valid;
// another size, or another format the backend can decode to the requested one -> adjusted, with
// a note per change; EINVAL (an unsupported format, as older drivers answer) or a format that
// cannot give the requested pixels -> invalid. Configure then sets it with VIDIOC_S_FMT and
// fails with kIoError if the driver answers differently from its TRY_FMT.
//   - Pixel formats delivered: Mono8 (from GREY, YUYV luma or MJPEG) and RGB8 (from YUYV or
//     MJPEG); Mono16 and BayerRG8 are invalid here. A region of interest (offset_x/y != 0) and
//     software trigger are invalid: V4L2 capture has neither here.
//   - frame_rate_hz: set with VIDIOC_S_PARM; rounded to the nearest interval that
//     VIDIOC_ENUM_FRAMEINTERVALS lists (adjusted); 0 asks for the fastest listed interval.
//     A device without V4L2_CAP_TIMEPERFRAME adjusts any requested rate to 0 with a note.
//   - exposure_us: V4L2_CID_EXPOSURE_AUTO is set to manual and V4L2_CID_EXPOSURE_ABSOLUTE to
//     exposure_us / 100 (its unit is 100 us), clamped and stepped to the control's range.
//     Unset: the exposure controls are not touched.
//   - gain_db: V4L2_CID_GAIN has no unit in V4L2, so the value is passed through as the raw
//     control value (clamped, stepped; V4L2_CID_AUTOGAIN turned off when present) and the
//     negotiation is always marked adjusted with a note saying so.
//   - buffer_count: asked of VIDIOC_REQBUFS at Start; the driver may grant another count.
//
// Frames: WaitFrame polls the device up to its timeout, dequeues a buffer, decodes it into a new
// Frame (one copy or decode per frame) and queues the buffer back. Timestamps are the buffer's
// CLOCK_MONOTONIC timestamps (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC), taken where the driver takes
// them (V4L2_BUF_FLAG_TSTAMP_SRC_SOE / _EOF; uvcvideo stamps the start of the frame) and not
// shifted to the exposure end; a driver without them is stamped with CLOCK_MONOTONIC at dequeue.
// `sequence` counts from 0 at Start from the driver's sequence numbers; a gap counts as underruns
// (the driver had no free buffer).
//
// Failure modes (WaitFrame):
//   - V4L2_BUF_FLAG_ERROR, a short payload (bytesused < the image size) or an MJPEG frame that
//     does not decode: counted in stats().failures, never delivered, the wait goes on.
//   - VIDIOC_DQBUF answering EIO: counted as a failure and returned as kIoError; the stream
//     stays on and the next WaitFrame may deliver again.
//   - ENODEV from any ioctl, or POLLERR/POLLHUP with the device gone (QUERYCAP answers ENODEV):
//     kDeviceLost, and the base class closes the backend. POLLERR with the device still there
//     is the driver's stream-error state: kIoError.
//   - no frame within the timeout: kTimeout.
//
// Threading: no thread of its own; everything runs on the Backend's owner thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/backend.h"
#include "capture/backends.h"
#include "capture/device_uri.h"
#include "capture/v4l2/v4l2_device.h"

namespace omnipolar::capture {

struct V4l2Options {
  std::string path;          // the device node, e.g. /dev/video0
  std::uint32_t fourcc = 0;  // device format to use; 0 = choose (see above)
};

class V4l2Backend : public Backend {
 public:
  // `opener` opens the device node at Open(); OpenSystemV4l2Device for the real thing.
  V4l2Backend(std::string uri, V4l2Options options, V4l2Opener opener);
  ~V4l2Backend() override;
  std::string backend_name() const override { return "v4l2"; }
  // The driver's card name and driver, e.g. "HD Webcam (uvcvideo)", once open.
  std::string model() const override;

 protected:
  Status OpenDevice() override;
  Negotiation ValidateConfig(const CaptureConfig& requested) const override;
  Status ApplyConfig(const CaptureConfig& negotiated) override;
  Status StartDevice() override;
  Status StopDevice() override;
  void CloseDevice() override;
  Result<Frame> WaitDeviceFrame(int timeout_ms) override;
  StreamStats DeviceStats() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Parses v4l2:///dev/videoN[?fourcc=XXXX]; kInvalidArgument for a target that is not an
// absolute path, an unknown parameter or a fourcc that is not four characters.
Result<V4l2Options> V4l2OptionsFromUri(const DeviceUri& uri);

Result<std::unique_ptr<Backend>> CreateV4l2Backend(const DeviceUri& uri);

// The /dev/video* nodes that answer VIDIOC_QUERYCAP as single-planar capture devices with
// streaming I/O (a UVC camera's metadata node is left out). No node: an empty list.
std::vector<DeviceInfo> ListV4l2Devices();
// The same over given nodes and opener (tests).
std::vector<DeviceInfo> ListV4l2Devices(const std::vector<std::string>& paths,
                                        const V4l2Opener& opener);
// /dev/video* in natural order (video2 before video10).
std::vector<std::string> V4l2DeviceNodes();

}  // namespace omnipolar::capture
