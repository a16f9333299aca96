#include "capture/aravis/stream_socket.h"

#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <cstdlib>

namespace omnipolar::capture {

bool SetUdpReceiveBufferByPort(std::uint16_t local_port, int bytes) {
  DIR* fds = opendir("/proc/self/fd");
  if (fds == nullptr) return false;
  bool set = false;
  while (dirent* entry = readdir(fds)) {
    char* end = nullptr;
    const long fd = std::strtol(entry->d_name, &end, 10);
    if (end == entry->d_name || *end != '\0' || fd == dirfd(fds)) continue;
    struct stat st {};
    if (fstat(static_cast<int>(fd), &st) != 0 || !S_ISSOCK(st.st_mode)) continue;
    int type = 0;
    socklen_t type_size = sizeof(type);
    if (getsockopt(static_cast<int>(fd), SOL_SOCKET, SO_TYPE, &type, &type_size) != 0 ||
        type != SOCK_DGRAM) {
      continue;
    }
    sockaddr_in address{};
    socklen_t address_size = sizeof(address);
    if (getsockname(static_cast<int>(fd), reinterpret_cast<sockaddr*>(&address), &address_size) !=
            0 ||
        address.sin_family != AF_INET || ntohs(address.sin_port) != local_port) {
      continue;
    }
    if (setsockopt(static_cast<int>(fd), SOL_SOCKET, SO_RCVBUF, &bytes, sizeof(bytes)) == 0) {
      set = true;
    }
  }
  closedir(fds);
  return set;
}

}  // namespace omnipolar::capture
