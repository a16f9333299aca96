// The system boundary of the v4l2 backend: the few calls it makes on a V4L2 device node
// (ioctl, mmap, munmap, poll, close) behind a small interface, so that the backend's logic can
// be exercised against a double that plays a driver (v4l2_fake_driver.h, tests only) and run
// unchanged against the kernel (OpenSystemV4l2Device).
//
// Conventions: every call returns 0 on success or a positive errno value (EINTR is retried
// inside the system implementation, never returned); `arg` of Ioctl is the structure of
// linux/videodev2.h that the request names. The device is opened non-blocking, so VIDIOC_DQBUF
// answers EAGAIN when no buffer is ready and Poll is the only place that waits.
//
// Threading: one V4l2Device is used by one thread at a time (the backend's owner thread).
// Failure modes: a device that is unplugged answers ENODEV to every ioctl and POLLERR|POLLHUP to
// poll (the kernel's v4l2_poll does exactly that once the video device is unregistered).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "capture/status.h"

namespace omnipolar::capture {

class V4l2Device {
 public:
  virtual ~V4l2Device() = default;

  // ioctl(fd, request, arg).
  virtual int Ioctl(unsigned long request, void* arg) = 0;
  // mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset); the address of the
  // mapping in *address. `offset` is the m.offset that VIDIOC_QUERYBUF returned.
  virtual int Mmap(std::size_t length, std::uint32_t offset, void** address) = 0;
  virtual int Munmap(void* address, std::size_t length) = 0;
  // poll() for POLLIN up to timeout_ms; *revents gets poll's revents (0 when it timed out).
  virtual int Poll(int timeout_ms, short* revents) = 0;
};

// Opens a device node. Errors: the errno of open(2) (ENOENT: no such node) in the Status
// message, with kNotFound for ENOENT / ENODEV / ENXIO and kIoError otherwise.
using V4l2Opener = std::function<Result<std::unique_ptr<V4l2Device>>(const std::string& path)>;

// The real thing: open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC) and the system calls; closes the
// descriptor when destroyed.
Result<std::unique_ptr<V4l2Device>> OpenSystemV4l2Device(const std::string& path);

// The status for a failed open(2) of `path` with `error` (an errno value).
Status OpenError(const std::string& path, int error);

// "VIDIOC_S_FMT" for the ioctls the backend uses, the number in hex otherwise (for messages).
std::string V4l2IoctlName(unsigned long request);

// "YUYV" from a V4L2 fourcc; non-printable bytes as '?'.
std::string FourccName(std::uint32_t fourcc);

}  // namespace omnipolar::capture
