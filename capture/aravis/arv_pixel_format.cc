#include "capture/aravis/arv_pixel_format.h"

namespace omnipolar::capture {

std::optional<PixelFormat> FromArvPixelFormat(ArvPixelFormat format) {
  switch (format) {
    case ARV_PIXEL_FORMAT_MONO_8:
      return PixelFormat::kMono8;
    case ARV_PIXEL_FORMAT_MONO_16:
      return PixelFormat::kMono16;
    case ARV_PIXEL_FORMAT_RGB_8_PACKED:
      return PixelFormat::kRGB8;
    case ARV_PIXEL_FORMAT_BAYER_RG_8:
      return PixelFormat::kBayerRG8;
    default:
      return std::nullopt;
  }
}

ArvPixelFormat ToArvPixelFormat(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono16:
      return ARV_PIXEL_FORMAT_MONO_16;
    case PixelFormat::kRGB8:
      return ARV_PIXEL_FORMAT_RGB_8_PACKED;
    case PixelFormat::kBayerRG8:
      return ARV_PIXEL_FORMAT_BAYER_RG_8;
    case PixelFormat::kMono8:
      break;
  }
  return ARV_PIXEL_FORMAT_MONO_8;
}

}  // namespace omnipolar::capture
