#include "capture/aravis/testing/netns.h"

#include <fcntl.h>
#include <sched.h>
#include <unistd.h>

#include <cstdio>
#include <random>

#include "capture/aravis/testing/peer_process.h"

namespace omnipolar::capture::testing {

std::optional<std::string> NetworkNamespace::Unavailable() {
  if (geteuid() != 0) return std::string("needs root to make a network namespace (ip netns add)");
  if (!FindExecutable("ip")) return std::string("needs the `ip` tool (iproute2)");
  return std::nullopt;
}

Result<std::unique_ptr<NetworkNamespace>> NetworkNamespace::Enter() {
  if (std::optional<std::string> why = Unavailable()) return Status(ErrorCode::kUnsupported, *why);
  const std::string ip = *FindExecutable("ip");
  std::random_device random;
  char suffix[16];
  std::snprintf(suffix, sizeof(suffix), "%08x", random());
  const std::string name = std::string("omnipolar-") + suffix;

  CommandResult added = RunCommand({ip, "netns", "add", name});
  if (added.exit_code != 0) {
    return Status(ErrorCode::kIoError, "ip netns add " + name + " failed: " + added.output);
  }
  auto fail = [&](const std::string& what) -> Status {
    RunCommand({ip, "netns", "del", name});
    return Status(ErrorCode::kIoError, what);
  };
  CommandResult lo = RunCommand({ip, "-n", name, "link", "set", "lo", "up"});
  if (lo.exit_code != 0) return fail("ip -n " + name + " link set lo up failed: " + lo.output);

  const int original = open("/proc/thread-self/ns/net", O_RDONLY | O_CLOEXEC);
  const int target = open(("/run/netns/" + name).c_str(), O_RDONLY | O_CLOEXEC);
  if (original < 0 || target < 0) {
    if (original >= 0) close(original);
    if (target >= 0) close(target);
    return fail("cannot open the namespace files of " + name);
  }
  const bool entered = setns(target, CLONE_NEWNET) == 0;
  close(target);
  if (!entered) {
    close(original);
    return fail("setns into " + name + " failed");
  }
  // Only the name goes: this process keeps the namespace alive, and a crash cannot leak it.
  RunCommand({ip, "netns", "del", name});
  return std::unique_ptr<NetworkNamespace>(new NetworkNamespace(name, original));
}

NetworkNamespace::~NetworkNamespace() {
  if (original_fd_ >= 0) {
    setns(original_fd_, CLONE_NEWNET);
    close(original_fd_);
  }
}

}  // namespace omnipolar::capture::testing
