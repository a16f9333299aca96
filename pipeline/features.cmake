# Correspondences between two catadioptric images: the mirror-annulus mask, mutual ratio matching
# of descriptors (its distance kernels in descriptor_distance), and MatchFeatures, which lifts the
# matches to bearings.
list(APPEND pipeline_sources features.cc feature_mask.cc feature_matching.cc descriptor_distance.cc)
list(APPEND pipeline_headers features.h feature_mask.h feature_matching.h descriptor_distance.h)
list(APPEND pipeline_test_sources features_test.cc descriptor_distance_test.cc)
