// The real side of the libcamera adapter (libcamera_camera.h): libcamera::CameraManager,
// Camera, CameraConfiguration, FrameBufferAllocator and Request.
//
// One CameraManager per process: libcamera aborts (LOG Fatal) when a second one is created while
// the first lives, so every provider, listing and camera shares one, created on first use and
// destroyed when the last user lets go. A process that creates its own CameraManager must not
// use this backend at the same time.
//
// Logging: libcamera 0.0.3 logs INFO and WARN lines to stderr from the CameraManager (e.g. "No
// IPA found"). Unless the environment already sets LIBCAMERA_LOG_LEVELS or LIBCAMERA_LOG_FILE,
// the first use sets LIBCAMERA_LOG_LEVELS=*:ERROR (setenv, before libcamera reads it); set it
// yourself to see more.
//
// Failure modes: a CameraManager that does not start (no /dev/media*, no udev) is reported as
// zero cameras with the reason in Listing::reason, never as a crash. Buffers are mapped with
// mmap of their dmabuf (plane 0, read-only); a buffer that does not map completes with
// data == nullptr, which the backend counts as a failure.
//
// Threading: List/Get from any thread (the manager is guarded); a camera from its owner thread,
// its callbacks on libcamera's thread as described in libcamera_camera.h.
#pragma once

#include <memory>
#include <string>

#include "capture/libcamera/libcamera_camera.h"

namespace omnipolar::capture {

// A provider over the process's shared CameraManager. Cheap: the manager starts on the first
// List/Get and is stopped when no provider call or camera holds it any more.
std::shared_ptr<LibcameraProvider> SystemLibcameraProvider();

}  // namespace omnipolar::capture
