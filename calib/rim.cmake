# Mirror rim: edge points, circle / ellipse fits, the detector, synthetic rim images.
list(APPEND calib_sources
  rim_circle_fit.cc rim_ellipse_fit.cc rim_edges.cc rim_fit.cc rim_synthetic.cc)
list(APPEND calib_headers
  rim_circle_fit.h rim_ellipse_fit.h rim_edges.h rim_fit.h rim_synthetic.h)
list(APPEND calib_test_sources
  rim_circle_fit_test.cc rim_ellipse_fit_test.cc rim_fit_test.cc)
# The Fig. 7 pattern, the camera's own reflection and the camera-to-mirror alignment.
list(APPEND calib_sources pattern.cc alignment_model.cc alignment.cc reflection_disc.cc)
list(APPEND calib_headers pattern.h alignment_model.h alignment.h reflection_disc.h)
list(APPEND calib_test_sources
  pattern_test.cc alignment_test.cc alignment_model_test.cc reflection_disc_test.cc)
