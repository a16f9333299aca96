// Child processes for tests: the camera servers the aravis tests talk to, and short commands
// (ip, tc). Output goes to a temporary log file (never a pipe a chatty peer could fill and block
// on), read back for readiness lines and failure messages.
//
// Failure modes: Start fails when the executable cannot be spawned; every wait is bounded by
// its timeout. The destructor stops a running child: SIGTERM, then SIGKILL after 2 s.
// Threading: one owner thread.
#pragma once

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

#include "capture/status.h"

namespace omnipolar::capture::testing {

class PeerProcess {
 public:
  static Result<PeerProcess> Start(const std::vector<std::string>& argv);
  PeerProcess(PeerProcess&& other) noexcept;
  PeerProcess& operator=(PeerProcess&& other) noexcept;
  ~PeerProcess();

  pid_t pid() const { return pid_; }
  bool running();
  // True once `text` appeared in the output; false on timeout or when the child exited first.
  bool WaitForOutput(const std::string& text, int timeout_ms);
  std::string output() const;
  void Signal(int signal);
  // Waits for the child to exit; returns its wait status, nothing on timeout.
  std::optional<int> WaitExit(int timeout_ms);
  // SIGTERM, then SIGKILL if it is still there after `grace_ms`; always reaps.
  void Stop(int grace_ms = 2000);

 private:
  PeerProcess() = default;
  pid_t pid_ = -1;
  std::optional<int> exit_status_;
  std::string log_path_;
};

// Runs a command to completion (bounded by timeout_ms, then killed); its exit code and output.
struct CommandResult {
  int exit_code = -1;  // -1: could not run, or killed on timeout
  std::string output;
};
CommandResult RunCommand(const std::vector<std::string>& argv, int timeout_ms = 5000);

// The absolute path of an executable, looked up in PATH and in /usr/sbin, /sbin.
std::optional<std::string> FindExecutable(const std::string& name);

// Whether a UDP socket of this thread's network namespace is bound to `port`.
bool UdpPortBound(int port);
bool WaitForUdpPort(int port, int timeout_ms);

}  // namespace omnipolar::capture::testing
