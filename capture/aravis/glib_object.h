// Small owners for GLib / Aravis objects: GObjectPtr<T> holds one reference to a GObject and
// drops it with g_object_unref; GErrorSlot collects the GError of an Aravis call and turns it
// into a capture Status.
//
// Conventions: GObjectPtr<T>::Adopt takes a reference the caller already owns (a "transfer full"
// return such as arv_camera_new); GObjectPtr<T>::Ref adds one of its own (a "transfer none" value).
// Threading: like std::unique_ptr, one owner; GObject reference counting itself is thread-safe, so
// an owner may be moved to another thread and released there.
#pragma once

#include <glib-object.h>

#include <string>
#include <utility>

#include "capture/status.h"

namespace omnipolar::capture {

template <typename T>
class GObjectPtr {
 public:
  GObjectPtr() = default;
  static GObjectPtr Adopt(T* object) { return GObjectPtr(object); }
  static GObjectPtr Ref(T* object) {
    if (object != nullptr) g_object_ref(object);
    return GObjectPtr(object);
  }
  ~GObjectPtr() { reset(); }
  GObjectPtr(GObjectPtr&& other) noexcept : object_(std::exchange(other.object_, nullptr)) {}
  GObjectPtr& operator=(GObjectPtr&& other) noexcept {
    if (this != &other) {
      reset();
      object_ = std::exchange(other.object_, nullptr);
    }
    return *this;
  }
  GObjectPtr(const GObjectPtr&) = delete;
  GObjectPtr& operator=(const GObjectPtr&) = delete;

  T* get() const { return object_; }
  explicit operator bool() const { return object_ != nullptr; }
  // Gives up the reference without dropping it (for "transfer full" parameters).
  T* release() { return std::exchange(object_, nullptr); }
  void reset() {
    if (object_ != nullptr) g_object_unref(std::exchange(object_, nullptr));
  }

 private:
  explicit GObjectPtr(T* object) : object_(object) {}
  T* object_ = nullptr;
};

// Pass `&slot.error` (or slot.out()) to an Aravis call, then ask ok() / ToStatus().
class GErrorSlot {
 public:
  GErrorSlot() = default;
  ~GErrorSlot() { g_clear_error(&error_); }
  GErrorSlot(const GErrorSlot&) = delete;
  GErrorSlot& operator=(const GErrorSlot&) = delete;

  GError** out() {
    g_clear_error(&error_);
    return &error_;
  }
  bool ok() const { return error_ == nullptr; }
  const GError* get() const { return error_; }
  std::string message() const { return error_ != nullptr ? error_->message : std::string(); }
  void clear() { g_clear_error(&error_); }

  // kOk when no error; otherwise the code that fits the Aravis device error (a GVCP timeout is
  // kDeviceLost: the device stopped answering), with `what` prefixed to Aravis' message.
  Status ToStatus(const std::string& what) const;

 private:
  GError* error_ = nullptr;
};

}  // namespace omnipolar::capture
