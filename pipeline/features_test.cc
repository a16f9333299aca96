// Correspondences against the simulator's ground truth: two views of the textured room rendered
// at known poses, so every match can be checked against the true epipolar geometry. Also the
// mask against the renderer's own pixel kinds, and the matcher on descriptors built to test
// its mutual and ratio rules.
#include "pipeline/features.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "capture/sim/scene_renderer.h"
#include "capture/sim/sim_backend.h"
#include "geometry/conic.h"
#include "geometry/epipolar.h"
#include "geometry/test_cameras.h"
#include "pipeline/feature_mask.h"
#include "pipeline/feature_matching.h"

namespace omnipolar {
namespace {

constexpr int kSide = 1024;
constexpr double kReflectionRad = 12.0 * M_PI / 180.0;
// A match is correct when u2 is within this distance of the true epipolar conic of u1: the
// detectors localise to about a pixel of the reduced image (~1 px here), and a wrong match
// lands anywhere on the mirror (hundreds of pixels off, except for the few that fall near the
// conic by chance).
constexpr double kEpipolarTolPx = 2.0;

struct Pair {
  cv::Mat image1, image2;
  Motion motion;  // X2 = R (X1 - t)
};

// The paper's camera (capture's DefaultSimCamera) at the room's origin and after a modest rig
// motion: 150 mm mostly along x, a 15 deg turn about a slightly tilted axis.
const Pair& RoomPair() {
  static const Pair pair = [] {
    capture::SceneRendererOptions options;
    options.reflection_half_angle_rad = kReflectionRad;
    capture::SceneRenderer renderer(
        capture::DefaultSimCamera(), kSide, kSide,
        std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 1), options);
    Pair p;
    p.motion.R = testing::RotationAbout({0.05, -0.03, 1.0}, 15.0 * M_PI / 180.0).transpose();
    p.motion.t = Eigen::Vector3d(140.0, -40.0, 20.0);
    p.image1.create(kSide, kSide, CV_8U);
    p.image2.create(kSide, kSide, CV_8U);
    // Camera 1 at the world origin, camera 2 at (R, t): X_camera2 = R (X_world - t).
    renderer.Render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), p.image1.data,
                    p.image1.step, 0);
    renderer.Render(p.motion.R, p.motion.t, p.image2.data, p.image2.step, 1);
    return p;
  }();
  return pair;
}

// Fraction of matches within kEpipolarTolPx of the true epipolar conic.
double EpipolarInlierRatio(const Correspondences& c, const Camera& cam, const Motion& motion) {
  const Eigen::Matrix3d E = EssentialFromMotion(motion.R, motion.t);
  int good = 0;
  for (Eigen::Index i = 0; i < c.u1.rows(); ++i) {
    const Eigen::Matrix3d A = EpipolarConic(E, c.u1.row(i).transpose(), cam, cam);
    if (ConicDistance(A, c.u2.row(i))(0) < kEpipolarTolPx) ++good;
  }
  return c.u1.rows() ? static_cast<double>(good) / c.u1.rows() : 0.0;
}

bool InsideMask(const cv::Mat& mask, double u, double v) {
  const int col = static_cast<int>(std::lround(u)), row = static_cast<int>(std::lround(v));
  return col >= 0 && row >= 0 && col < mask.cols && row < mask.rows &&
         mask.at<std::uint8_t>(row, col) != 0;
}

// --- AnnulusMask against the renderer's pixel kinds ----------------------------------------

cv::Mat ScenePixels(const capture::SceneRenderer& r) {
  cv::Mat scene(r.height(), r.width(), CV_8U);
  for (int v = 0; v < r.height(); ++v) {
    for (int u = 0; u < r.width(); ++u) {
      scene.at<std::uint8_t>(v, u) = r.kind(u, v) == capture::PixelKind::kScene ? 255 : 0;
    }
  }
  return scene;
}

class AnnulusMaskTest : public ::testing::TestWithParam<ModelId> {};

// Without a margin the mask is the renderer's scene pixels up to the rasterisation of the two
// borders: the pixels that differ are fewer than the borders' length.
TEST_P(AnnulusMaskTest, IsTheRenderedAnnulusUpToItsBorders) {
  const auto cam = std::make_shared<const Camera>(testing::TestCamera(GetParam()));
  capture::SceneRendererOptions options;
  options.reflection_half_angle_rad = kReflectionRad;
  const capture::SceneRenderer renderer(
      cam, kSide, kSide, std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 0),
      options);
  const cv::Mat scene = ScenePixels(renderer);
  const cv::Mat mask = AnnulusMask(*cam, kSide, kSide, kReflectionRad, 0.0);
  cv::Mat scene_edges;  // the border pixels of the scene region
  cv::morphologyEx(scene, scene_edges, cv::MORPH_GRADIENT, cv::Mat());
  const int border_px = cv::countNonZero(scene_edges);
  const int differ = cv::countNonZero(mask != scene);
  EXPECT_LT(differ, border_px) << "mask and renderer differ in " << differ << " pixels";
  EXPECT_GT(cv::countNonZero(mask), 100000);
}

// With a margin every mask pixel is at least the margin away from any pixel that is not scene
// (1 px slack for the rasterised borders), and the mask still holds most of the scene.
TEST_P(AnnulusMaskTest, MarginKeepsClearOfTheBorders) {
  constexpr double kMarginPx = 10.0;
  const auto cam = std::make_shared<const Camera>(testing::TestCamera(GetParam()));
  capture::SceneRendererOptions options;
  options.reflection_half_angle_rad = kReflectionRad;
  const capture::SceneRenderer renderer(
      cam, kSide, kSide, std::make_shared<const capture::Scene>(capture::SceneKind::kRoom, 0),
      options);
  cv::Mat scene = ScenePixels(renderer);
  // Pixels outside the frame count as not scene too.
  cv::rectangle(scene, cv::Rect(0, 0, kSide, kSide), cv::Scalar(0), 1);
  cv::Mat distance;
  cv::distanceTransform(scene, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const cv::Mat mask = AnnulusMask(*cam, kSide, kSide, kReflectionRad, kMarginPx);
  int too_close = 0;
  for (int v = 0; v < kSide; ++v) {
    for (int u = 0; u < kSide; ++u) {
      if (mask.at<std::uint8_t>(v, u) && distance.at<float>(v, u) < kMarginPx - 1.0) ++too_close;
    }
  }
  EXPECT_EQ(too_close, 0);
  EXPECT_GT(cv::countNonZero(mask), 0.8 * cv::countNonZero(scene));
}

INSTANTIATE_TEST_SUITE_P(AllModels, AnnulusMaskTest,
                         ::testing::Values(ModelId::kHyperbolic, ModelId::kElliptic,
                                           ModelId::kParabolic, ModelId::kUnified));

TEST(AnnulusMask, ZeroHalfAngleMasksNoDisc) {
  const Camera cam = testing::PaperHyperbolic();
  const cv::Mat mask = AnnulusMask(cam, kSide, kSide, 0.0, 0.0);
  EXPECT_NE(mask.at<std::uint8_t>(511, 511), 0);
  EXPECT_EQ(AnnulusMask(cam, kSide, kSide, kReflectionRad, 0.0).at<std::uint8_t>(511, 511), 0);
}

TEST(AnnulusMask, BadArgumentsThrow) {
  const Camera cam = testing::PaperHyperbolic();
  EXPECT_THROW(AnnulusMask(cam, 0, kSide, kReflectionRad, 5.0), std::invalid_argument);
  EXPECT_THROW(AnnulusMask(cam, kSide, 20000, kReflectionRad, 5.0), std::invalid_argument);
  EXPECT_THROW(AnnulusMask(cam, kSide, kSide, M_PI / 2, 5.0), std::invalid_argument);
  EXPECT_THROW(AnnulusMask(cam, kSide, kSide, -0.1, 5.0), std::invalid_argument);
  EXPECT_THROW(AnnulusMask(cam, kSide, kSide, kReflectionRad, NAN), std::invalid_argument);
  EXPECT_THROW(AnnulusMask(cam, kSide, kSide, kReflectionRad, -1.0), std::invalid_argument);
}

// --- MutualRatioMatches on built descriptors -------------------------------------------------

// Random binary rows; `flip` bits of each flipped at random in the copy.
cv::Mat RandomBits(int rows, int bytes, std::mt19937& rng) {
  cv::Mat d(rows, bytes, CV_8U);
  cv::randu(d, 0, 256);  // OpenCV's own RNG: deterministic per process start
  (void)rng;
  return d;
}

void FlipBits(cv::Mat& d, int row, int count, std::mt19937& rng) {
  std::uniform_int_distribution<int> bit(0, d.cols * 8 - 1);
  std::set<int> flipped;
  while (static_cast<int>(flipped.size()) < count) flipped.insert(bit(rng));
  for (int b : flipped) d.at<std::uint8_t>(row, b / 8) ^= static_cast<std::uint8_t>(1u << (b % 8));
}

TEST(MutualRatioMatches, RecoversAPermutationOfNoisyCopies) {
  const std::uint64_t seed = testing::SeedFromTestName();
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  cv::theRNG().state = seed;
  constexpr int kRows = 300;
  const cv::Mat a = RandomBits(kRows, 61, rng);
  std::vector<int> perm(kRows);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  cv::Mat b(kRows, 61, CV_8U);
  for (int i = 0; i < kRows; ++i) {
    a.row(i).copyTo(b.row(perm[i]));
    FlipBits(b, perm[i], 20, rng);  // 20 of 488 bits; random rows differ in ~244
  }
  const auto matches = MutualRatioMatches(a, b, DescriptorMetric::kHamming, 0.8);
  ASSERT_EQ(matches.size(), static_cast<size_t>(kRows)) << "seed " << seed;
  for (const auto& m : matches) {
    EXPECT_EQ(m.index2, perm[m.index1]) << "seed " << seed;
    EXPECT_EQ(m.distance, 20.0f);
  }
}

// Row 0 of set 1 has two near-identical candidates (the ratio test drops it); rows 1 and 2 of
// set 1 both have row 1 of set 2 as nearest, and only the closer (row 1) is its mutual match.
TEST(MutualRatioMatches, DropsAmbiguousAndNonMutualPairs) {
  const std::uint64_t seed = testing::SeedFromTestName();
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  cv::theRNG().state = seed;
  cv::Mat a = RandomBits(3, 61, rng);
  cv::Mat b = RandomBits(40, 61, rng);  // rows 3.. are far from everything
  a.row(0).copyTo(b.row(0));
  a.row(0).copyTo(b.row(2));
  FlipBits(b, 0, 10, rng);
  FlipBits(b, 2, 11, rng);  // row 0's nearest 10 bits away, second 11: ratio 0.91 > 0.8
  a.row(1).copyTo(b.row(1));
  FlipBits(b, 1, 5, rng);
  a.row(1).copyTo(a.row(2));
  FlipBits(a, 2, 30, rng);  // a2 is nearest to b1 (<= 35 bits, random rows ~244) but a1 is closer
  const auto matches = MutualRatioMatches(a, b, DescriptorMetric::kHamming, 0.8);
  ASSERT_EQ(matches.size(), 1u) << "seed " << seed;
  EXPECT_EQ(matches[0].index1, 1);
  EXPECT_EQ(matches[0].index2, 1);
  // Ratio 1 keeps row 0 (its nearest is strictly closer), still not row 2.
  const auto loose = MutualRatioMatches(a, b, DescriptorMetric::kHamming, 1.0);
  ASSERT_EQ(loose.size(), 2u) << "seed " << seed;
  EXPECT_EQ(loose[0].index1, 0);
  EXPECT_EQ(loose[0].index2, 0);
}

TEST(MutualRatioMatches, FloatDescriptorsUseEuclideanDistance) {
  cv::Mat a = (cv::Mat_<float>(2, 3) << 0, 0, 0, 10, 0, 0);
  cv::Mat b = (cv::Mat_<float>(3, 3) << 10, 0, 3, 0, 4, 0, 50, 50, 50);
  const auto matches = MutualRatioMatches(a, b, DescriptorMetric::kEuclidean, 0.8);
  ASSERT_EQ(matches.size(), 2u);
  EXPECT_EQ(matches[0].index2, 1);
  EXPECT_FLOAT_EQ(matches[0].distance, 4.0f);  // sqrt(16): the ratio 4 / sqrt(109) passes
  EXPECT_EQ(matches[1].index2, 0);
  EXPECT_FLOAT_EQ(matches[1].distance, 3.0f);
}

// The integer kernel for 8-bit vectors (SIFT's) gives what OpenCV's float distance gives.
TEST(MutualRatioMatches, ByteVectorsMatchTheirFloatCopies) {
  const std::uint64_t seed = testing::SeedFromTestName();
  cv::theRNG().state = seed;
  cv::Mat a(500, 128, CV_8U), b(400, 128, CV_8U);
  cv::randu(a, 0, 256);
  cv::randu(b, 0, 256);
  a.rowRange(0, 300).copyTo(b.rowRange(100, 400));  // 300 true pairs, noise added below
  cv::Mat noise(300, 128, CV_8U);
  cv::randu(noise, 0, 8);
  cv::Mat noisy = b.rowRange(100, 400);
  cv::add(noisy, noise, noisy);  // saturating
  cv::Mat af, bf;
  a.convertTo(af, CV_32F);
  b.convertTo(bf, CV_32F);
  const auto bytes = MutualRatioMatches(a, b, DescriptorMetric::kEuclidean, 0.8);
  const auto floats = MutualRatioMatches(af, bf, DescriptorMetric::kEuclidean, 0.8);
  ASSERT_EQ(bytes.size(), floats.size()) << "seed " << seed;
  EXPECT_GE(bytes.size(), 300u);
  for (size_t k = 0; k < bytes.size(); ++k) {
    EXPECT_EQ(bytes[k].index1, floats[k].index1);
    EXPECT_EQ(bytes[k].index2, floats[k].index2);
    // Float sums of 128 squares of whole numbers < 2^24 are exact, so are both distances.
    EXPECT_FLOAT_EQ(bytes[k].distance, floats[k].distance);
  }
}

TEST(MutualRatioMatches, BadArgumentsThrow) {
  constexpr auto kHamming = DescriptorMetric::kHamming;
  constexpr auto kEuclidean = DescriptorMetric::kEuclidean;
  const cv::Mat bits(4, 61, CV_8U, cv::Scalar(0));
  const cv::Mat floats(4, 61, CV_32F, cv::Scalar(0));
  EXPECT_THROW(MutualRatioMatches(bits, floats, kHamming, 0.8), std::invalid_argument);
  EXPECT_THROW(MutualRatioMatches(floats, floats, kHamming, 0.8), std::invalid_argument);
  EXPECT_THROW(MutualRatioMatches(bits, bits.colRange(0, 32), kHamming, 0.8),
               std::invalid_argument);
  const cv::Mat doubles(4, 8, CV_64F, 0.0);
  EXPECT_THROW(MutualRatioMatches(doubles, doubles, kEuclidean, 0.8), std::invalid_argument);
  EXPECT_THROW(MutualRatioMatches(bits, bits, static_cast<DescriptorMetric>(5), 0.8),
               std::invalid_argument);
  EXPECT_THROW(MutualRatioMatches(bits, bits, kHamming, 0.0), std::invalid_argument);
  EXPECT_THROW(MutualRatioMatches(bits, bits, kHamming, 1.5), std::invalid_argument);
  EXPECT_TRUE(MutualRatioMatches(bits, cv::Mat(), kHamming, 0.8).empty());
}

// --- MatchFeatures on a rendered pair ---------------------------------------------------------

struct DetectorCase {
  FeatureOptions::Detector detector;
  const char* name;
  int min_matches;          // measured: AKAZE 840, SIFT 1700 (max_features 4000)
  double min_inlier_ratio;  // measured: AKAZE 0.985, SIFT 0.96
};

class MatchFeaturesTest : public ::testing::TestWithParam<DetectorCase> {};

TEST_P(MatchFeaturesTest, MatchesAgreeWithTheTrueMotion) {
  const DetectorCase& param = GetParam();
  const Pair& pair = RoomPair();
  const Camera& cam = *capture::DefaultSimCamera();
  FeatureOptions options;
  options.detector = param.detector;
  const Correspondences c = MatchFeatures(pair.image1, pair.image2, cam, cam, options);
  const Eigen::Index n = c.u1.rows();
  const double inliers = EpipolarInlierRatio(c, cam, pair.motion);
  std::printf("%s: %d / %d keypoints, %ld matches, %.3f within %.0f px of the true conic\n",
              param.name, c.keypoints1, c.keypoints2, static_cast<long>(n), inliers,
              kEpipolarTolPx);
  EXPECT_GE(n, param.min_matches);
  EXPECT_GE(inliers, param.min_inlier_ratio);
  ASSERT_EQ(c.u2.rows(), n);
  ASSERT_EQ(c.x1.rows(), n);
  ASSERT_EQ(c.x2.rows(), n);
  ASSERT_EQ(c.descriptor_distance.size(), n);
  EXPECT_LE(n, std::min(c.keypoints1, c.keypoints2));

  const cv::Mat mask =
      AnnulusMask(cam, kSide, kSide, options.reflection_half_angle_rad, options.margin_px);
  std::set<std::pair<double, double>> seen1, seen2;
  for (Eigen::Index i = 0; i < n; ++i) {
    EXPECT_TRUE(InsideMask(mask, c.u1(i, 0), c.u1(i, 1))) << "u1 " << c.u1.row(i);
    EXPECT_TRUE(InsideMask(mask, c.u2(i, 0), c.u2(i, 1))) << "u2 " << c.u2.row(i);
    // Mutual matching: no keypoint in two matches (keypoints at one pixel are one keypoint).
    EXPECT_TRUE(seen1.insert({c.u1(i, 0), c.u1(i, 1)}).second) << "u1 twice " << c.u1.row(i);
    EXPECT_TRUE(seen2.insert({c.u2(i, 0), c.u2(i, 1)}).second) << "u2 twice " << c.u2.row(i);
    Eigen::Vector3d d1, d2;
    ASSERT_TRUE(cam.Bearing(c.u1.row(i).transpose(), &d1));
    ASSERT_TRUE(cam.Bearing(c.u2.row(i).transpose(), &d2));
    EXPECT_LT((c.x1.row(i).transpose() - d1).norm(), 1e-12);
    EXPECT_LT((c.x2.row(i).transpose() - d2).norm(), 1e-12);
    EXPECT_GE(c.descriptor_distance(i), 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Detectors, MatchFeaturesTest,
    ::testing::Values(DetectorCase{FeatureOptions::Detector::kAkaze, "akaze", 500, 0.95},
                      DetectorCase{FeatureOptions::Detector::kSift, "sift", 800, 0.90}),
    [](const auto& info) { return std::string(info.param.name); });

// The second image's thread changes nothing but the time.
TEST(MatchFeatures, ThreadedAndSequentialAgree) {
  const Pair& pair = RoomPair();
  const Camera& cam = *capture::DefaultSimCamera();
  FeatureOptions options;
  options.parallel_images = true;
  const Correspondences threaded = MatchFeatures(pair.image1, pair.image2, cam, cam, options);
  options.parallel_images = false;
  const Correspondences sequential = MatchFeatures(pair.image1, pair.image2, cam, cam, options);
  ASSERT_GT(threaded.u1.rows(), 0);
  EXPECT_EQ(threaded.u1, sequential.u1);
  EXPECT_EQ(threaded.u2, sequential.u2);
}

// A camera of its image: the same pair seen as if by a camera whose reflection is wider masks
// more, and nothing returned lies in the wider disc.
TEST(MatchFeatures, RespectsTheReflectionOption) {
  const Pair& pair = RoomPair();
  const Camera& cam = *capture::DefaultSimCamera();
  FeatureOptions options;
  options.reflection_half_angle_rad = 40.0 * M_PI / 180.0;
  const Correspondences c = MatchFeatures(pair.image1, pair.image2, cam, cam, options);
  ASSERT_GT(c.u1.rows(), 50);
  const cv::Mat wide = AnnulusMask(cam, kSide, kSide, options.reflection_half_angle_rad, 0.0);
  for (Eigen::Index i = 0; i < c.u1.rows(); ++i) {
    EXPECT_TRUE(InsideMask(wide, c.u1(i, 0), c.u1(i, 1)));
    EXPECT_TRUE(InsideMask(wide, c.u2(i, 0), c.u2(i, 1)));
  }
}

TEST(MatchFeatures, BadInputThrows) {
  const Pair& pair = RoomPair();
  const Camera& cam = *capture::DefaultSimCamera();
  const cv::Mat colour(kSide, kSide, CV_8UC3, cv::Scalar(0));
  const cv::Mat wide(kSide, kSide, CV_16U, cv::Scalar(0));
  EXPECT_THROW(MatchFeatures(cv::Mat(), pair.image2, cam, cam), std::invalid_argument);
  EXPECT_THROW(MatchFeatures(pair.image1, colour, cam, cam), std::invalid_argument);
  EXPECT_THROW(MatchFeatures(wide, pair.image2, cam, cam), std::invalid_argument);
  const auto bad = [&](auto change) {
    FeatureOptions o;
    change(o);
    EXPECT_THROW(o.Check(), std::invalid_argument);
    EXPECT_THROW(MatchFeatures(pair.image1, pair.image2, cam, cam, o), std::invalid_argument);
  };
  bad([](FeatureOptions& o) { o.ratio = 0.0; });
  bad([](FeatureOptions& o) { o.ratio = 1.01; });
  bad([](FeatureOptions& o) { o.ratio = NAN; });
  bad([](FeatureOptions& o) { o.max_features = 0; });
  bad([](FeatureOptions& o) { o.downscale = 0; });
  bad([](FeatureOptions& o) { o.downscale = 5; });
  bad([](FeatureOptions& o) { o.margin_px = -1.0; });
  bad([](FeatureOptions& o) { o.margin_px = INFINITY; });
  bad([](FeatureOptions& o) { o.reflection_half_angle_rad = M_PI / 2; });
  bad([](FeatureOptions& o) { o.akaze_threshold = 0.0; });
  bad([](FeatureOptions& o) { o.akaze_octave_layers = 0; });
  bad([](FeatureOptions& o) { o.detector = static_cast<FeatureOptions::Detector>(7); });
  FeatureOptions().Check();  // the defaults are valid
}

// An image with no texture has no keypoints, and so no matches: an empty result, not an error.
TEST(MatchFeatures, FlatImagesGiveNoMatches) {
  const Camera& cam = *capture::DefaultSimCamera();
  const cv::Mat flat(kSide, kSide, CV_8U, cv::Scalar(128));
  const Correspondences c = MatchFeatures(flat, flat, cam, cam);
  EXPECT_EQ(c.u1.rows(), 0);
  EXPECT_EQ(c.keypoints1, 0);
}

}  // namespace
}  // namespace omnipolar
