// The frame buffers of one Aravis stream, handed to the reader without a copy: the ArvBuffers'
// memory is owned here, and a Frame delivered from an ArvBuffer points into that memory. When
// the last copy of the Frame's `buffer` shared_ptr is dropped (the reader is done, or the
// FrameQueue dropped the frame), the ArvBuffer goes back to the stream for the camera to fill.
// So between the socket and Frame::data there is exactly one pixel copy, the one Aravis makes
// from each received packet into the ArvBuffer; this code makes none.
//
// Lifetime: the pool must outlive the stream it is attached to (a stream writes into the pool's
// memory): Detach(), release the stream, then drop the pool. Frames may outlive both: each holds
// the pool alive through its deleter, and after Detach() their buffers are simply freed.
// Threading: Lend / Recycle / Detach / Contains are safe from any thread (one mutex); a Frame's
// buffer may be released on any thread, e.g. a Python thread.
#pragma once

#include <arv.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "capture/aravis/glib_object.h"
#include "capture/frame.h"

namespace omnipolar::capture {

class ArvBufferPool : public std::enable_shared_from_this<ArvBufferPool> {
 public:
  // `count` buffers of `bytes` each (the camera's payload).
  static std::shared_ptr<ArvBufferPool> Create(std::size_t count, std::size_t bytes);
  ~ArvBufferPool();
  ArvBufferPool(const ArvBufferPool&) = delete;
  ArvBufferPool& operator=(const ArvBufferPool&) = delete;

  // Queues every buffer on the stream (keeps a reference to it until Detach).
  void Attach(ArvStream* stream);
  // From now on no buffer goes back to the stream.
  void Detach();

  // A Frame whose pixels are `popped`'s image data (a buffer of this pool, just popped from the
  // stream: the pool takes over that reference). The caller fills the metadata.
  Frame Lend(ArvBuffer* popped, int width, int height, PixelFormat format, std::size_t stride_bytes,
             const std::uint8_t* data);
  // Gives a popped buffer straight back (a failed frame).
  void Recycle(ArvBuffer* popped);
  // Whether `data` points into this pool's memory (i.e. a frame was delivered without a copy).
  bool Contains(const std::uint8_t* data) const;
  std::size_t buffer_bytes() const { return bytes_; }

 private:
  struct Slot {
    std::vector<std::uint8_t> memory;
    GObjectPtr<ArvBuffer> buffer;  // the pool's own reference; the stream holds another
  };
  ArvBufferPool(std::size_t count, std::size_t bytes);

  const std::size_t bytes_;
  std::vector<std::unique_ptr<Slot>> slots_;
  mutable std::mutex mutex_;
  GObjectPtr<ArvStream> stream_;  // null once detached
};

}  // namespace omnipolar::capture
