# Motion refinement with its covariance (Ceres): the Sampson error in pixels over (R, unit t).
list(APPEND pipeline_sources refine_fit.cc refine_motion.cc refine_sampson.cc)
list(APPEND pipeline_headers refine_fit.h refine_motion.h refine_sampson.h)
list(APPEND pipeline_test_sources refine_motion_test.cc refine_sampson_test.cc)
