// The on-disk form of a recorded frame, shared by `omnipolar capture` (writing) and replay://
// (reading): <folder>/frame_<index>.png (lossless: 8- or 16-bit grey, or RGB; a Bayer mosaic is
// stored as its raw 8-bit plane) beside frame_<index>.json with the metadata:
//   {"width": 1024, "height": 1024, "pixel_format": "Mono8", "timestamp_ns": 123,
//    "sequence": 0, "device_id": "sim://", "complete": true, "exposure_us": 0, "gain_db": 0}
// Each file is written to <name>.tmp, fsynced, renamed, and the folder fsynced, the sidecar
// last: a reader (even after a power cut) sees a recorded frame complete or not at all. The
// sidecar is written and read by a JSON library (nlohmann/json): any device id (quotes,
// backslashes, control characters, non-ASCII UTF-8) round-trips.
#pragma once

#include <string>
#include <vector>

#include "capture/frame.h"
#include "capture/status.h"

namespace omnipolar::capture {

// Writes frame `index` into `folder` (which must exist). kInvalidArgument for an empty frame,
// a device id that is not UTF-8, or a non-finite exposure or gain; kIoError if the system
// refuses a write, fsync or rename (naming the file).
Status WriteFrameFiles(const Frame& frame, const std::string& folder, std::uint64_t index);

// The recorded frames of a folder, by index (the sidecars' stems, sorted).
Result<std::vector<std::string>> ListRecordedFrames(const std::string& folder);

// Reads one recorded frame from its sidecar path (…/frame_000012.json); pixels bit-exact.
// A bad sidecar is kIoError naming the file and what is wrong: not JSON, not an object, a
// missing width, height or pixel_format, or a field of the wrong type (expected and found).
Result<Frame> ReadFrameFiles(const std::string& sidecar_path);

// Reads a plain image (PNG, PGM, JPEG, ...) as Mono8, Mono16 or RGB8.
Result<Frame> ReadImageFile(const std::string& path);

}  // namespace omnipolar::capture
