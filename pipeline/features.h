// Correspondences between two catadioptric images (docs/design.md §6): features detected in each
// mirror annulus (feature_mask.h), matched by mutual nearest neighbours with Lowe's ratio test
// (feature_matching.h), lifted to unit bearings through each frame's camera model.
//
// Detector: AKAZE by default, for time and outlier ratio. Measured on a 1024 x 1024 sim room pair
// (the paper's camera, 150 mm / 15 deg; features_test.cc), both detecting on the half-size image:
// AKAZE (2 sublevels an octave) 805 matches, 98.4 % within 2 px of the true epipolar conic, 26 ms
// an image to detect (two cores); SIFT (max 4000 keypoints) 1903 matches, 96.6 %, 126 ms an image
// and a matching 20x longer (3800 x 3800 128-byte vectors against 1200 x 1200 61-byte strings: 200
// against 10 ms). AKAZE's matches are fewer but plenty for E, and only AKAZE fits the 80 ms
// for a pair end to end. bench/features_pair.py compares both with OpenCV's own Python pipeline.
//
// Speed: the detectors dominate (their scale spaces cost per pixel of the whole image, not per
// feature), so by default they run on the image reduced 2 x 2 (`downscale`) and the matches'
// pixels are mapped back to full resolution. Full resolution costs ~4.5x the time for 3x the
// matches and 2.5x smaller motion errors, whose translations also lose a part shared across
// pairs: what the offline batch runs (docs/design.md §11). The matcher is brute force over the full
// distance matrix: FLANN (LSH for AKAZE's bits, kd-trees for SIFT) was 5x slower for AKAZE at these
// sizes and, for SIFT, no faster than the exact byte kernel (and approximate). OpenCV's pool
// parallelises AKAZE well (26 ms an image on two threads against 50 on one), so the images run one
// after the other by default: a second thread for the second image (parallel_images) measured no
// faster, as both cores are already busy.
//
// Thread safety: MatchFeatures has no shared state; it uses OpenCV's pool (cv::parallel_for_),
// whose size it leaves as the process set it (cv::setNumThreads), and with parallel_images one
// thread of its own.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <opencv2/core/mat.hpp>

#include "geometry/camera.h"
#include "pipeline/feature_mask.h"

namespace omnipolar {

struct FeatureOptions {
  enum class Detector {
    kAkaze,  // binary MLDB descriptors (61 bytes), Hamming distance
    kSift,   // 128 floats, Euclidean distance
  };
  Detector detector = Detector::kAkaze;
  // Lowe's ratio, in (0, 1]: a match is kept when its nearest neighbour is closer than `ratio`
  // times the second nearest. Lower keeps fewer and surer matches.
  double ratio = 0.8;
  // Keypoints kept per image, the strongest (detector response) first; 1..100000. More costs
  // matching time quadratically.
  int max_features = 4000;
  // Detection runs on the image reduced by this factor (pixel area averaging): 1 (full
  // resolution, about 4x slower) to 4. Returned pixels are always full-resolution pixels.
  int downscale = 2;
  // The camera's own reflection (as SceneRendererOptions): [0, pi/2); 0 masks none.
  double reflection_half_angle_rad = 12.0 * M_PI / 180.0;
  // Full-resolution pixels kept clear inside the rim, outside the reflection and along the frame.
  double margin_px = 10.0;
  // AKAZE's detector response threshold (OpenCV's default 1e-3): lower finds more, weaker points.
  double akaze_threshold = 1e-3;
  // AKAZE's sublevels per octave of its scale space, 1..8 (OpenCV's default 4). Its cost is about
  // linear in them; on sim pairs 2 gives 80% of the matches of 4 at the same 98% correct, in 40%
  // of the time.
  int akaze_octave_layers = 2;
  // Detect in the second image on a thread of its own while the first runs on the caller's.
  // Off by default: OpenCV's pool already keeps two cores busy within one image (see above).
  bool parallel_images = false;

  // Throws std::invalid_argument naming the first option out of range.
  void Check() const;
};

struct Correspondences {
  RowMatrixX2d u1, u2;                  // pixels (full resolution) of the matches, one row each
  RowMatrixX3d x1, x2;                  // their unit bearings in each camera's frame F
  Eigen::VectorXd descriptor_distance;  // Hamming bits (AKAZE) or Euclidean distance (SIFT)
  int keypoints1 = 0;  // keypoints found in each annulus (after the max_features cap)
  int keypoints2 = 0;
};

// Matches image1 (seen by cam1) against image2 (cam2): 8-bit single-channel images, any size
// (each camera's K is for its own image's pixels). Every returned pixel lies inside its image's
// AnnulusMask and back-projects through its camera (matches with a NaN bearing are dropped);
// no pixel of either image appears in two matches (SIFT's several orientations at one pixel
// give at most one). Rows are ordered by the keypoint order of
// image 1 (strongest first). Throws std::invalid_argument for an empty or non-CV_8UC1 image or
// bad options.
Correspondences MatchFeatures(const cv::Mat& image1, const cv::Mat& image2, const Camera& cam1,
                              const Camera& cam2, const FeatureOptions& options = {});

// The size of OpenCV's pool, which MatchFeatures uses, for the whole process. Debian's OpenCV
// runs on TBB, which takes every core and ignores OPENCV_FOR_THREADS_NUM: a process that runs one
// pair per core (a batch worker) must say 1 here, or each pair takes a second core from its
// neighbour. threads <= 0 sets OpenCV's default: OPENCV_FOR_THREADS_NUM if set, else every core
// (only this call reads the variable). Throws nothing.
void SetFeatureThreads(int threads);
int FeatureThreads();

}  // namespace omnipolar
