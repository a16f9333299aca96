# Correspondences between two catadioptric images: the mirror-annulus mask, mutual ratio matching
# of descriptors, and MatchFeatures, which lifts the matches to bearings.
list(APPEND pipeline_sources features.cc feature_mask.cc feature_matching.cc)
list(APPEND pipeline_headers features.h feature_mask.h feature_matching.h)
list(APPEND pipeline_test_sources features_test.cc)
