#include "capture/v4l2/v4l2_device.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace omnipolar::capture {
namespace {

class SystemV4l2Device : public V4l2Device {
 public:
  explicit SystemV4l2Device(int fd) : fd_(fd) {}
  ~SystemV4l2Device() override { ::close(fd_); }

  int Ioctl(unsigned long request, void* arg) override {
    for (;;) {
      if (::ioctl(fd_, request, arg) == 0) return 0;
      if (errno != EINTR) return errno;
    }
  }

  int Mmap(std::size_t length, std::uint32_t offset, void** address) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                     static_cast<off_t>(offset));
    if (p == MAP_FAILED) return errno;
    *address = p;
    return 0;
  }

  int Munmap(void* address, std::size_t length) override {
    return ::munmap(address, length) == 0 ? 0 : errno;
  }

  int Poll(int timeout_ms, short* revents) override {
    pollfd p{fd_, POLLIN, 0};
    for (;;) {
      const int n = ::poll(&p, 1, timeout_ms);
      if (n >= 0) {
        *revents = n == 0 ? 0 : p.revents;
        return 0;
      }
      // A signal cut the wait short; waiting the full timeout again keeps the bound loose but
      // finite, and the backend re-checks its own deadline after every Poll.
      if (errno != EINTR) return errno;
    }
  }

 private:
  int fd_;
};

}  // namespace

Status OpenError(const std::string& path, int error) {
  const std::string what = "cannot open " + path + ": " + std::strerror(error);
  if (error == ENOENT || error == ENODEV || error == ENXIO) {
    return Status(ErrorCode::kNotFound, what);
  }
  if (error == EACCES || error == EPERM) {
    return Status(ErrorCode::kIoError, what + " (is the user in the 'video' group?)");
  }
  return Status(ErrorCode::kIoError, what);
}

Result<std::unique_ptr<V4l2Device>> OpenSystemV4l2Device(const std::string& path) {
  int fd;
  do {
    fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  } while (fd < 0 && errno == EINTR);
  if (fd < 0) return OpenError(path, errno);
  return std::unique_ptr<V4l2Device>(new SystemV4l2Device(fd));
}

std::string V4l2IoctlName(unsigned long request) {
  switch (request) {
    case VIDIOC_QUERYCAP:
      return "VIDIOC_QUERYCAP";
    case VIDIOC_ENUM_FMT:
      return "VIDIOC_ENUM_FMT";
    case VIDIOC_G_FMT:
      return "VIDIOC_G_FMT";
    case VIDIOC_S_FMT:
      return "VIDIOC_S_FMT";
    case VIDIOC_TRY_FMT:
      return "VIDIOC_TRY_FMT";
    case VIDIOC_ENUM_FRAMEINTERVALS:
      return "VIDIOC_ENUM_FRAMEINTERVALS";
    case VIDIOC_G_PARM:
      return "VIDIOC_G_PARM";
    case VIDIOC_S_PARM:
      return "VIDIOC_S_PARM";
    case VIDIOC_QUERYCTRL:
      return "VIDIOC_QUERYCTRL";
    case VIDIOC_G_CTRL:
      return "VIDIOC_G_CTRL";
    case VIDIOC_S_CTRL:
      return "VIDIOC_S_CTRL";
    case VIDIOC_REQBUFS:
      return "VIDIOC_REQBUFS";
    case VIDIOC_QUERYBUF:
      return "VIDIOC_QUERYBUF";
    case VIDIOC_QBUF:
      return "VIDIOC_QBUF";
    case VIDIOC_DQBUF:
      return "VIDIOC_DQBUF";
    case VIDIOC_STREAMON:
      return "VIDIOC_STREAMON";
    case VIDIOC_STREAMOFF:
      return "VIDIOC_STREAMOFF";
    default:
      break;
  }
  char text[32];
  std::snprintf(text, sizeof text, "ioctl 0x%lx", request);
  return text;
}

std::string FourccName(std::uint32_t fourcc) {
  std::string name(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) name[i] = c;
  }
  return name;
}

}  // namespace omnipolar::capture
