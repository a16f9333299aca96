// Runs the release of objects that may block for seconds on a thread of its own. A GigE Vision
// device that has gone away makes every Aravis call on the way out (the stream's and the
// device's farewell register writes, the heartbeat thread's last retries) wait for its GVCP
// timeout, 5 tries of 500 ms each, one after the other: about 11 s in all for a camera killed
// mid-stream (measured with Aravis 0.8.26). Releasing those objects on the owner thread would hold
// WaitFrame's DeviceLost, and Close(), far past their promises; the backend hands them over here.
//
// Threading: callable from any thread. The release threads are detached: a release still
// running when the process exits is abandoned with it (the camera is gone and the kernel closes
// the sockets), so that a process never waits at exit for a dead camera.
// WaitForBackgroundReleases() lets a caller (a test) wait, bounded, for the ones started so far.
#pragma once

#include <chrono>
#include <functional>

namespace omnipolar::capture {

void ReleaseInBackground(std::function<void()> release);
// True when every release started so far has finished within `timeout`.
bool WaitForBackgroundReleases(std::chrono::milliseconds timeout);
// Releases started and not finished yet.
int PendingBackgroundReleases();

}  // namespace omnipolar::capture
