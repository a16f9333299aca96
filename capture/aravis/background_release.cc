#include "capture/aravis/background_release.h"

#include <condition_variable>
#include <mutex>
#include <thread>

namespace omnipolar::capture {
namespace {

struct Pending {
  std::mutex mutex;
  std::condition_variable done;
  int count = 0;
};

// Never destroyed: detached release threads may still use it while the process exits.
Pending& ThePending() {
  static Pending* pending = new Pending;
  return *pending;
}

}  // namespace

void ReleaseInBackground(std::function<void()> release) {
  Pending& pending = ThePending();
  {
    std::lock_guard lock(pending.mutex);
    ++pending.count;
  }
  std::thread([release = std::move(release), &pending]() mutable {
    release();
    release = nullptr;  // whatever the closure held goes before we say we are done
    std::lock_guard lock(pending.mutex);
    --pending.count;
    pending.done.notify_all();
  }).detach();
}

bool WaitForBackgroundReleases(std::chrono::milliseconds timeout) {
  Pending& pending = ThePending();
  std::unique_lock lock(pending.mutex);
  return pending.done.wait_for(lock, timeout, [&] { return pending.count == 0; });
}

int PendingBackgroundReleases() {
  Pending& pending = ThePending();
  std::lock_guard lock(pending.mutex);
  return pending.count;
}

}  // namespace omnipolar::capture
