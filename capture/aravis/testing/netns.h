// A network namespace of the test's own, holding only `lo` (up), so that GigE Vision traffic in
// tests goes to 127.0.0.1 of a network no one else uses (docs/design.md §4).
//
// Enter() runs `ip netns add omnipolar-<random>` and `ip -n <name> link set lo up`, moves the
// calling thread into the namespace (setns), then removes the name at once (`ip netns del`): the
// namespace lives on for as long as this process and its children use it, and nothing is left
// behind when the test ends, however it ends. Child processes and threads started afterwards by
// this thread are inside it too. The destructor moves the thread back to its original namespace.
//
// Call Enter() on the main thread before any thread that opens sockets exists.
// Failure modes: Unavailable() names what is missing (root, the `ip` tool); Enter() returns the
// failing command and its output.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "capture/status.h"

namespace omnipolar::capture::testing {

class NetworkNamespace {
 public:
  static std::optional<std::string> Unavailable();
  static Result<std::unique_ptr<NetworkNamespace>> Enter();
  ~NetworkNamespace();
  NetworkNamespace(const NetworkNamespace&) = delete;
  NetworkNamespace& operator=(const NetworkNamespace&) = delete;

  const std::string& name() const { return name_; }

 private:
  NetworkNamespace(std::string name, int original_fd)
      : name_(std::move(name)), original_fd_(original_fd) {}
  std::string name_;
  int original_fd_ = -1;
};

}  // namespace omnipolar::capture::testing
