// One Start..Stop of the aravis backend (aravis_backend.h): the Aravis stream, its buffers, the
// frame queue and the two threads, the pump (finished buffers -> frames, loss verdicts) and the
// prober (a register read when the stream is quiet). Held by a shared_ptr so that, when the
// camera is gone, the whole session can be released on another thread (background_release.h).
//
// Threading: the backend's owner thread creates it, starts pump and prober on PumpLoop and
// ProbeLoop, calls RequestStop, Stats and Release; the fields marked "pump thread only" belong
// to PumpLoop.
#pragma once

#include <arv.h>

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "capture/aravis/arv_buffer_pool.h"
#include "capture/aravis/frame_id_unwrapper.h"
#include "capture/aravis/glib_object.h"
#include "capture/aravis/link_watchdog.h"
#include "capture/backend.h"
#include "capture/frame_queue.h"

namespace omnipolar::capture {

// Metadata every frame of a stream carries.
struct FrameMetadata {
  std::string device_id;
  double exposure_us = 0.0;
  double gain_db = 0.0;
};

struct StreamSession {
  GObjectPtr<ArvStream> stream;
  GObjectPtr<ArvDevice> device;  // for the prober; a reference of its own
  bool is_gv = false;
  std::shared_ptr<ArvBufferPool> pool;
  std::unique_ptr<FrameQueue> queue;
  std::shared_ptr<LinkWatchdog> watchdog;
  FrameMetadata metadata;
  FrameIdUnwrapper unwrapper;  // pump thread only
  // Frame ids of the latest failed buffers (pump thread only): Aravis sometimes closes one
  // frame twice as failed (a frame closed on missing packets, then met again through its late
  // packets), which must count as one failure.
  std::array<guint64, 64> recent_failed_ids{};
  std::size_t recent_failed_next = 0;
  std::atomic<std::uint64_t> failures{0};
  std::atomic<bool> stop{false};
  std::mutex probe_mutex;
  std::condition_variable probe_wake;
  std::thread pump;
  std::thread prober;

  // Asks the pump and the prober to stop (the prober is woken); Release joins them.
  void RequestStop();
  // Takes finished buffers from Aravis, hands good ones over as frames, watches for loss.
  void PumpLoop();
  // A buffer that will not be delivered: counted once per frame, and given back.
  void Reject(ArvBuffer* buffer);
  // A finished buffer: a frame lent to the queue when complete and well formed, else Reject.
  void Deliver(ArvBuffer* buffer);
  // Reads a register whenever the stream has been quiet a while, so that a camera that sends
  // no frames (waiting for a trigger, a slow rate) still shows it is alive.
  void ProbeLoop();
  // Aravis' counters for this stream, plus ours.
  StreamStats Stats() const;
  // Everything after the threads were asked to stop. May block for seconds on a dead camera
  // (the prober's read, the stream's farewell commands): run it in the background then.
  void Release();
};

}  // namespace omnipolar::capture
