// Aravis' pixel-format codes for the formats omnipolar delivers (Mono8, Mono16, RGB8, BayerRG8).
#pragma once

#include <arv.h>

#include <optional>

#include "capture/config.h"

namespace omnipolar::capture {

// None for a format omnipolar does not deliver.
std::optional<PixelFormat> FromArvPixelFormat(ArvPixelFormat format);
ArvPixelFormat ToArvPixelFormat(PixelFormat format);

}  // namespace omnipolar::capture
