// Sizes the receive buffer of an Aravis GigE Vision stream socket before the first frame.
//
// Aravis applies the stream's socket-buffer property from its stream thread when it starts
// filling a frame, so the first frame of every stream still meets the kernel's default buffer
// (208 KiB here) and, at 1 MiB per frame, loses packets: the first frame after Start(), and the
// first triggered frame, would fail. This finds the stream's UDP socket in this process by its
// local port (arv_gv_stream_get_port) and sets SO_RCVBUF on it at once; Aravis later sets the
// same size again.
//
// Failure modes: returns false when no UDP socket of this process is bound to the port, or the
// kernel refuses the size (it caps SO_RCVBUF at net.core.rmem_max without error).
// Threading: any thread; it only reads /proc/self/fd and calls getsockname/setsockopt.
#pragma once

#include <cstdint>

namespace omnipolar::capture {

bool SetUdpReceiveBufferByPort(std::uint16_t local_port, int bytes);

}  // namespace omnipolar::capture
