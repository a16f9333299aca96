#include "capture/aravis/arv_buffer_pool.h"

namespace omnipolar::capture {

std::shared_ptr<ArvBufferPool> ArvBufferPool::Create(std::size_t count, std::size_t bytes) {
  return std::shared_ptr<ArvBufferPool>(new ArvBufferPool(count, bytes));
}

ArvBufferPool::ArvBufferPool(std::size_t count, std::size_t bytes) : bytes_(bytes) {
  slots_.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    auto slot = std::make_unique<Slot>();
    slot->memory.resize(bytes);
    // Preallocated memory: Aravis writes into it and never frees it.
    slot->buffer = GObjectPtr<ArvBuffer>::Adopt(
        arv_buffer_new_full(bytes, slot->memory.data(), slot.get(), nullptr));
    slots_.push_back(std::move(slot));
  }
}

ArvBufferPool::~ArvBufferPool() = default;

void ArvBufferPool::Attach(ArvStream* stream) {
  std::lock_guard lock(mutex_);
  stream_ = GObjectPtr<ArvStream>::Ref(stream);
  for (const auto& slot : slots_) {
    // The stream takes a reference of its own ("transfer full").
    arv_stream_push_buffer(stream, ARV_BUFFER(g_object_ref(slot->buffer.get())));
  }
}

void ArvBufferPool::Detach() {
  std::lock_guard lock(mutex_);
  stream_.reset();
}

void ArvBufferPool::Recycle(ArvBuffer* popped) {
  std::lock_guard lock(mutex_);
  if (stream_) {
    arv_stream_push_buffer(stream_.get(), popped);  // hands our reference back
  } else {
    g_object_unref(popped);
  }
}

Frame ArvBufferPool::Lend(ArvBuffer* popped, int width, int height, PixelFormat format,
                          std::size_t stride_bytes, const std::uint8_t* data) {
  auto* slot = static_cast<Slot*>(const_cast<void*>(arv_buffer_get_user_data(popped)));
  Frame frame;
  frame.width = width;
  frame.height = height;
  frame.format = format;
  frame.stride_bytes = stride_bytes;
  // Aliasing the slot's vector; the deleter gives the ArvBuffer back instead of freeing.
  frame.buffer = std::shared_ptr<std::vector<std::uint8_t>>(
      &slot->memory,
      [pool = shared_from_this(), popped](std::vector<std::uint8_t>*) { pool->Recycle(popped); });
  frame.data = const_cast<std::uint8_t*>(data);
  return frame;
}

bool ArvBufferPool::Contains(const std::uint8_t* data) const {
  for (const auto& slot : slots_) {
    const std::uint8_t* begin = slot->memory.data();
    if (data >= begin && data < begin + slot->memory.size()) return true;
  }
  return false;
}

}  // namespace omnipolar::capture
