#include "capture/aravis/glib_object.h"

#include <arv.h>

namespace omnipolar::capture {

Status GErrorSlot::ToStatus(const std::string& what) const {
  if (error_ == nullptr) return Status::Ok();
  ErrorCode code = ErrorCode::kIoError;
  if (error_->domain == ARV_DEVICE_ERROR) {
    switch (static_cast<ArvDeviceError>(error_->code)) {
      case ARV_DEVICE_ERROR_TIMEOUT:
      case ARV_DEVICE_ERROR_NOT_CONNECTED:
      case ARV_DEVICE_ERROR_TRANSFER_ERROR:
        code = ErrorCode::kDeviceLost;
        break;
      case ARV_DEVICE_ERROR_NOT_FOUND:
        code = ErrorCode::kNotFound;
        break;
      case ARV_DEVICE_ERROR_FEATURE_NOT_FOUND:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_NOT_IMPLEMENTED:
        code = ErrorCode::kUnsupported;
        break;
      case ARV_DEVICE_ERROR_INVALID_PARAMETER:
      case ARV_DEVICE_ERROR_PROTOCOL_ERROR_INVALID_PARAMETER:
        code = ErrorCode::kInvalidArgument;
        break;
      default:
        break;
    }
  }
  return Status(code, what + ": " + error_->message);
}

}  // namespace omnipolar::capture
