# libcamera://<id>: cameras through libcamera 0.0.x. The backend's logic sits behind the adapter
# interface of libcamera_camera.h; libcamera_system.cc is the only file that calls libcamera.
omnipolar_add_library(capture_libcamera
  SOURCES libcamera_backend.cc libcamera_formats.cc libcamera_system.cc
  HEADERS libcamera_backend.h libcamera_camera.h libcamera_formats.h libcamera_system.h
  DEPS omnipolar::capture_core PkgConfig::LIBCAMERA)

# The camera double is test code: it is compiled into the test only.
omnipolar_add_test(capture_libcamera_test
  SOURCES libcamera_fake_camera.cc libcamera_backend_test.cc libcamera_system_test.cc
  DEPS omnipolar::capture_libcamera PkgConfig::LIBCAMERA)
