#include "capture/aravis/testing/peer_process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <utility>

extern char** environ;

namespace omnipolar::capture::testing {
namespace {

using Clock = std::chrono::steady_clock;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

Result<PeerProcess> PeerProcess::Start(const std::vector<std::string>& argv) {
  if (argv.empty()) return Status(ErrorCode::kInvalidArgument, "empty command");
  char log_template[] = "/tmp/omnipolar-peer-XXXXXX.log";
  const int log_fd = mkstemps(log_template, 4);
  if (log_fd < 0) return Status(ErrorCode::kIoError, "cannot create a log file in /tmp");

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, log_fd, 1);
  posix_spawn_file_actions_adddup2(&actions, log_fd, 2);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(log_fd);
  if (rc != 0) {
    unlink(log_template);
    return Status(ErrorCode::kIoError, "cannot spawn " + argv[0] + ": " + std::strerror(rc));
  }
  PeerProcess p;
  p.pid_ = pid;
  p.log_path_ = log_template;
  return p;
}

PeerProcess::PeerProcess(PeerProcess&& other) noexcept { *this = std::move(other); }

PeerProcess& PeerProcess::operator=(PeerProcess&& other) noexcept {
  if (this != &other) {
    Stop();
    if (!log_path_.empty()) unlink(log_path_.c_str());
    pid_ = std::exchange(other.pid_, -1);
    exit_status_ = std::exchange(other.exit_status_, std::nullopt);
    log_path_ = std::exchange(other.log_path_, std::string());
  }
  return *this;
}

PeerProcess::~PeerProcess() {
  Stop();
  if (!log_path_.empty()) unlink(log_path_.c_str());
}

bool PeerProcess::running() {
  if (pid_ < 0 || exit_status_) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    exit_status_ = status;
    return false;
  }
  return true;
}

std::string PeerProcess::output() const { return log_path_.empty() ? "" : ReadFile(log_path_); }

bool PeerProcess::WaitForOutput(const std::string& text, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (true) {
    if (output().find(text) != std::string::npos) return true;
    if (!running() || Clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void PeerProcess::Signal(int signal) {
  if (running()) kill(pid_, signal);
}

std::optional<int> PeerProcess::WaitExit(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (running()) {
    if (Clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return exit_status_;
}

void PeerProcess::Stop(int grace_ms) {
  if (!running()) return;
  kill(pid_, SIGTERM);
  if (WaitExit(grace_ms)) return;
  kill(pid_, SIGKILL);
  WaitExit(2000);
}

CommandResult RunCommand(const std::vector<std::string>& argv, int timeout_ms) {
  CommandResult result;
  Result<PeerProcess> p = PeerProcess::Start(argv);
  if (!p.ok()) {
    result.output = p.status().message();
    return result;
  }
  std::optional<int> status = p->WaitExit(timeout_ms);
  if (!status) {
    p->Stop(200);
    result.output = p->output() + "\n(killed after " + std::to_string(timeout_ms) + " ms)";
    return result;
  }
  result.exit_code = WIFEXITED(*status) ? WEXITSTATUS(*status) : -1;
  result.output = p->output();
  return result;
}

std::optional<std::string> FindExecutable(const std::string& name) {
  if (name.find('/') != std::string::npos) {
    if (access(name.c_str(), X_OK) == 0) return name;
    return std::nullopt;
  }
  std::string path = std::getenv("PATH") != nullptr ? std::getenv("PATH") : "";
  path += ":/usr/sbin:/sbin:/usr/bin:/bin";
  std::stringstream dirs(path);
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + name;
    struct stat st {};
    if (stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) &&
        access(candidate.c_str(), X_OK) == 0) {
      return candidate;
    }
  }
  return std::nullopt;
}

bool UdpPortBound(int port) {
  char hex_port[8];
  std::snprintf(hex_port, sizeof(hex_port), ":%04X", port);
  std::ifstream udp("/proc/thread-self/net/udp");
  std::string line;
  std::getline(udp, line);  // header
  while (std::getline(udp, line)) {
    std::stringstream fields(line);
    std::string slot, local;
    fields >> slot >> local;
    if (local.size() > 5 && local.compare(local.size() - 5, 5, hex_port) == 0) return true;
  }
  return false;
}

bool WaitForUdpPort(int port, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (!UdpPortBound(port)) {
    if (Clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

}  // namespace omnipolar::capture::testing
