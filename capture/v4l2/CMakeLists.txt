# v4l2:///dev/videoN: Video4Linux2 capture devices (USB / UVC cameras), mmap streaming. One job a
# file: the backend's state machine (v4l2_backend), negotiation (v4l2_negotiation), streaming
# (v4l2_streaming), which nodes are capture devices (v4l2_listing), decoding (v4l2_decode) and
# the system boundary (v4l2_device).
omnipolar_add_library(capture_v4l2
  SOURCES v4l2_backend.cc v4l2_decode.cc v4l2_device.cc v4l2_listing.cc v4l2_negotiation.cc
          v4l2_streaming.cc
  HEADERS v4l2_backend.h v4l2_decode.h v4l2_device.h v4l2_listing.h v4l2_negotiation.h
          v4l2_streaming.h
  DEPS omnipolar::capture_core opencv_core opencv_imgproc opencv_imgcodecs)

# The driver double is test code: it is compiled into the test only.
omnipolar_add_test(capture_v4l2_test
  SOURCES v4l2_fake_driver.cc v4l2_backend_test.cc v4l2_decode_test.cc v4l2_real_device_test.cc
  DEPS omnipolar::capture_v4l2)
