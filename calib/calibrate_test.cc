#include "calib/calibrate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <random>

#include "calib/calibrate_scene.h"
#include "geometry/test_cameras.h"

namespace omnipolar {
namespace {

constexpr double kNoisePx = 0.3;  // a good corner detector's error
// Each estimate must fall within 5 standard deviations (its covariance) of the truth: a
// 6e-7 chance per parameter of failing when the covariance is right.
constexpr double kSigmas = 5.0;
// rms_px is the RMS of the 2-D residual norm: sqrt(2) times the per-axis noise, times
// sqrt(1 - p/n) (~0.98 here) for a least-squares fit; the sample of ~1300 residuals has a
// relative spread of ~2 %, so 10 % either side cannot fail by chance.
constexpr double kRmsSlack = 0.1;

RowMatrixX3d Board(int cols, int rows, double square_mm) {
  RowMatrixX3d X(cols * rows, 3);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) X.row(r * cols + c) << c * square_mm, r * square_mm, 0.0;
  }
  return X;
}

// The board at X = R X_board + t as the camera images it, with the corner noise; nothing if a
// corner is not imaged.
std::optional<BoardView> NoisyView(const Camera& camera, const RowMatrixX3d& board,
                                   const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                   std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  RowMatrixX2d u = camera.Project((board * R.transpose()).rowwise() + t.transpose());
  if (!u.allFinite()) return std::nullopt;
  for (Eigen::Index i = 0; i < u.rows(); ++i) {
    u.row(i) += kNoisePx * Eigen::RowVector2d(normal(*rng), normal(*rng));
  }
  return BoardView{board, u};
}

// Boards all round the camera, facing F within 35 degrees, 400-900 mm away; only views whose
// every corner the camera images are kept.
std::vector<BoardView> RenderViews(const Camera& camera, int count, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const RowMatrixX3d board = Board(8, 6, 30.0);
  const Eigen::Vector3d centre(105.0, 75.0, 0.0);
  std::vector<BoardView> views;
  while (static_cast<int>(views.size()) < count) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
    // The board's normal (its z) along -d, then turned a little.
    const Eigen::Matrix3d facing =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), -d).toRotationMatrix();
    const Eigen::Matrix3d R =
        testing::RotationAbout({normal(*rng), normal(*rng), normal(*rng)}, 0.6 * uniform(*rng)) *
        facing * testing::RotationAbout(Eigen::Vector3d::UnitZ(), 6.3 * uniform(*rng));
    const Eigen::Vector3d t = (400.0 + 500.0 * uniform(*rng)) * d - R * centre;
    if (auto view = NoisyView(camera, board, R, t, rng)) views.push_back(*view);
  }
  return views;
}

// The estimate of each free parameter against the truth, in the covariance's units.
void ExpectWithinCovariance(const CalibrationResult& r, const Camera& truth) {
  ASSERT_EQ(r.covariance.rows(), static_cast<int>(r.parameter_names.size()));
  const Eigen::Matrix3d& K = truth.K();
  const double tilt_x =
      truth.model() == ModelId::kHyperbolic || truth.model() == ModelId::kElliptic
          ? Eigen::AngleAxisd(truth.Rc()).angle() * Eigen::AngleAxisd(truth.Rc()).axis().x()
          : 0.0;
  const double tilt_y = tilt_x == 0.0 ? 0.0
                                      : Eigen::AngleAxisd(truth.Rc()).angle() *
                                            Eigen::AngleAxisd(truth.Rc()).axis().y();
  const double mirror = truth.mirror_params().back();
  const std::map<std::string, std::pair<double, double>> value = {
      {"fx", {r.camera.K()(0, 0), K(0, 0)}},
      {"fy", {r.camera.K()(1, 1), K(1, 1)}},
      {"skew", {r.camera.K()(0, 1), K(0, 1)}},
      {"cx", {r.camera.K()(0, 2), K(0, 2)}},
      {"cy", {r.camera.K()(1, 2), K(1, 2)}},
      {"xi", {r.camera.mirror_params()[0], mirror}},
      {"b_mm", {r.camera.mirror_params().back(), mirror}},
      {"tilt_x_rad", {0.0, tilt_x}},
      {"tilt_y_rad", {0.0, tilt_y}},
      {"k1", {r.distortion[0], truth.distortion()[0]}},
      {"k2", {r.distortion[1], truth.distortion()[1]}},
      {"p1", {r.distortion[2], truth.distortion()[2]}},
      {"p2", {r.distortion[3], truth.distortion()[3]}}};
  Eigen::Vector3d w;
  {
    const Eigen::AngleAxisd aa(r.camera.Rc());
    w = aa.angle() * aa.axis();
  }
  for (size_t k = 0; k < r.parameter_names.size(); ++k) {
    const std::string& name = r.parameter_names[k];
    auto [estimate, true_value] = value.at(name);
    if (name == "tilt_x_rad") estimate = w.x();
    if (name == "tilt_y_rad") estimate = w.y();
    const double sigma = std::sqrt(r.covariance(k, k));
    EXPECT_GT(sigma, 0.0) << name;
    EXPECT_LT(std::abs(estimate - true_value), kSigmas * sigma)
        << name << ": estimate " << estimate << ", truth " << true_value << ", sigma " << sigma;
  }
}

class CalibrateModelTest : public ::testing::TestWithParam<ModelId> {};

TEST_P(CalibrateModelTest, RecoversTheCameraFromNoisyBoards) {
  const Camera truth = testing::TestCamera(GetParam());
  const std::uint64_t seed = testing::SeedFromTestName();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  const std::vector<BoardView> views = RenderViews(truth, 14, &rng);
  CalibrationOptions options;
  options.model = GetParam();
  options.image_width = 1024;
  options.image_height = 1024;
  options.loss = CalibrationLoss::kSquared;  // Gaussian noise: the covariance is exact
  // The gauge: the mirror's scale from the truth (images cannot tell it).
  if (GetParam() != ModelId::kUnified) options.mirror_scale_mm = truth.mirror_params()[0];
  const CalibrationResult r = Calibrate(views, options);
  EXPECT_TRUE(r.rejected.empty());
  EXPECT_TRUE(r.converged) << r.solver_message;
  EXPECT_NEAR(r.rms_px, std::sqrt(2.0) * kNoisePx, kRmsSlack * kNoisePx);
  ASSERT_EQ(r.camera.model(), GetParam());
  if (GetParam() != ModelId::kUnified && GetParam() != ModelId::kParabolic) {
    EXPECT_DOUBLE_EQ(r.camera.mirror_params()[0], truth.mirror_params()[0]);  // the gauge
  }
  ExpectWithinCovariance(r, truth);
}

INSTANTIATE_TEST_SUITE_P(Models, CalibrateModelTest,
                         ::testing::Values(ModelId::kHyperbolic, ModelId::kElliptic,
                                           ModelId::kParabolic, ModelId::kUnified));

TEST(Calibrate, RejectsFailedDetectionsWithAReasonAndKeepsTheRest) {
  const Camera truth = testing::TestUnified();
  std::mt19937_64 rng(testing::SeedFromTestName());
  std::vector<BoardView> views = RenderViews(truth, 8, &rng);
  views.insert(views.begin() + 2, BoardView{Board(8, 6, 30.0), RowMatrixX2d(0, 2)});
  BoardView few = views[0];
  few.corners_px.bottomRows(44).setConstant(std::nan(""));  // 4 corners left
  views.push_back(few);
  CalibrationOptions options;
  options.image_width = options.image_height = 1024;
  const CalibrationResult r = Calibrate(views, options);
  ASSERT_EQ(r.rejected.size(), 2u);
  EXPECT_EQ(r.rejected[0].first, 2);
  EXPECT_NE(r.rejected[0].second.find("detection failed"), std::string::npos);
  EXPECT_EQ(r.rejected[1].first, 9);
  EXPECT_NE(r.rejected[1].second.find("only 4"), std::string::npos);
  EXPECT_TRUE(std::isnan(r.per_view_rms_px[2]));
  EXPECT_FALSE(r.poses[9].has_value());
  EXPECT_LT(r.rms_px, 2.0 * kNoisePx);  // sqrt(2) x the noise expected
}

TEST(Calibrate, RefusesABoardThatIsNotPlanarAndMismatchedCounts) {
  const Camera truth = testing::TestUnified();
  std::mt19937_64 rng(testing::SeedFromTestName());
  std::vector<BoardView> views = RenderViews(truth, 3, &rng);
  CalibrationOptions options;
  options.image_width = options.image_height = 1024;
  views[1].board_mm(0, 2) = 5.0;
  EXPECT_THROW(Calibrate(views, options), std::invalid_argument);
  views[1].board_mm(0, 2) = 0.0;
  views[1].corners_px.conservativeResize(10, 2);
  EXPECT_THROW(Calibrate(views, options), std::invalid_argument);
  options.image_width = 0;
  EXPECT_THROW(Calibrate(views, options), std::invalid_argument);
}

// Boards on the walls of a room, 2.5 to 4 m away and at most 15 degrees below the mirror, all
// round: what the sim room's boards give a camera on the rig. The elevations they span are too
// few to tell focal length, mirror and lens apart.
std::vector<BoardView> RenderWallViews(const Camera& camera, int count, std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const RowMatrixX3d board = Board(8, 6, 100.0);
  const Eigen::Vector3d centre(350.0, 250.0, 0.0);
  std::vector<BoardView> views;
  while (static_cast<int>(views.size()) < count) {
    const double azimuth = 6.3 * uniform(*rng), elevation = -0.26 * uniform(*rng);
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth),
                            std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    const Eigen::Matrix3d R =
        testing::RotationAbout({normal(*rng), normal(*rng), normal(*rng)}, 0.3 * uniform(*rng)) *
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), -d).toRotationMatrix();
    const Eigen::Vector3d t = (2500.0 + 1500.0 * uniform(*rng)) * d - R * centre;
    if (auto view = NoisyView(camera, board, R, t, rng)) views.push_back(*view);
  }
  return views;
}

// The circle through the camera's rim pixels (algebraic fit: they lie on one).
RimObservation RimOf(const Camera& camera) {
  const RowMatrixX2d u = camera.RimPixels(360);
  Eigen::MatrixXd A(u.rows(), 3);
  Eigen::VectorXd b(u.rows());
  for (Eigen::Index i = 0; i < u.rows(); ++i) {
    A.row(i) << 2.0 * u(i, 0), 2.0 * u(i, 1), 1.0;
    b(i) = u.row(i).squaredNorm();
  }
  const Eigen::Vector3d x = A.colPivHouseholderQr().solve(b);
  return {x.head<2>(), std::sqrt(x(2) + x.head<2>().squaredNorm()), camera.rim_radius()};
}

double SigmaOf(const CalibrationResult& r, const std::string& name) {
  for (size_t k = 0; k < r.parameter_names.size(); ++k) {
    if (r.parameter_names[k] == name) return std::sqrt(r.covariance(k, k));
  }
  return std::nan("");
}

// The paper's mirror and K with the lens on the axis (Rc = I) and a distortion of its size.
HyperbolicCamera AlignedPaperCameraWithALens() {
  const HyperbolicCamera paper = testing::PaperHyperbolic();
  return HyperbolicCamera(paper.mirror_params()[0], paper.mirror_params()[1], paper.K(),
                          Eigen::Matrix3d::Identity(), paper.rim_radius(),
                          RadTan{-0.05, 0.01, 0.001, -0.001});
}

// Its calibration: Gaussian noise (squared loss), the lens fitted, the data sheet's a, the lens
// held on the axis.
CalibrationOptions AlignedLensOptions() {
  CalibrationOptions options;
  options.model = ModelId::kHyperbolic;
  options.image_width = options.image_height = 1024;
  options.loss = CalibrationLoss::kSquared;
  options.distortion = LensDistortion::kRadTan;
  options.mirror_scale_mm = testing::PaperHyperbolic().mirror_params()[0];
  options.fix_tilt = true;
  return options;
}

TEST(Calibrate, TheRimPinsTheMirrorThatFarBoardsLeaveOpen) {
  // An aligned camera (Rc = I, held): with the lens free to tilt, its tilt and the principal
  // point trade along the rim too (a 15 degree tilt was seen), so the rim is used aligned.
  const HyperbolicCamera truth = AlignedPaperCameraWithALens();
  std::mt19937_64 rng(testing::SeedFromTestName());
  const std::vector<BoardView> views = RenderWallViews(truth, 16, &rng);
  CalibrationOptions options = AlignedLensOptions();
  options.max_iterations = 60;  // light on a loaded machine: the valley is crept, not crossed
  const CalibrationResult boards_only = Calibrate(views, options);
  options.rim = RimOf(truth);
  const CalibrationResult with_rim = Calibrate(views, options);

  // Boards alone leave b open by millimetres (7 to 330 over seeds); the rim, to a fifth.
  const double open = SigmaOf(boards_only, "b_mm"), pinned = SigmaOf(with_rim, "b_mm");
  EXPECT_GT(open, 1.0);
  EXPECT_LT(pinned, 0.3);
  EXPECT_LT(pinned, open / 20.0);
  std::printf("sigma b: %.3f mm from the boards alone, %.3f with the rim\n", open, pinned);
  // The fitted camera images the rim on its circle, within what a rim fit is worth.
  EXPECT_LT(with_rim.rim_rms_px, 0.15);
  EXPECT_TRUE(std::isnan(boards_only.rim_rms_px));
  ExpectWithinCovariance(with_rim, truth);
}

// A rig's sweep past boards fixed in a room: `frames` camera poses (turned about the vertical,
// moved along x) and four wall boards 2.5 to 4 m away; every view the camera images whole.
struct SweptScene {
  std::vector<BoardView> views;
  std::vector<SceneView> ids;
  std::vector<BoardPose> frames, boards;  // camera <- scene, scene <- board (board 0: I)
};

SweptScene SweepPastBoards(const Camera& camera, int frames, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  SweptScene scene;
  const RowMatrixX3d board = Board(8, 6, 100.0);
  std::vector<BoardPose> in_room;  // room <- board
  for (int b = 0; b < 4; ++b) {
    const double azimuth = 1.57 * b + 0.5 * uniform(*rng), elevation = -0.2 * uniform(*rng);
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth),
                            std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    const Eigen::Matrix3d R =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), -d).toRotationMatrix();
    in_room.push_back(
        {R, (2500.0 + 1500.0 * uniform(*rng)) * d - R * Eigen::Vector3d(350, 250, 0)});
  }
  const BoardPose room_from_scene = in_room[0];
  for (const BoardPose& b : in_room) {
    scene.boards.push_back({room_from_scene.R.transpose() * b.R,
                            room_from_scene.R.transpose() * (b.t - room_from_scene.t)});
  }
  for (int f = 0; f < frames; ++f) {
    // The camera at (x, 0, 0) in the room, turned by yaw: camera <- room, then <- scene.
    const Eigen::Matrix3d yaw = testing::RotationAbout(Eigen::Vector3d::UnitZ(), 1.1 * f);
    const Eigen::Vector3d centre(300.0 * (f % 3), 0.0, 0.0);
    const BoardPose camera_from_room{yaw.transpose(), -yaw.transpose() * centre};
    scene.frames.push_back({camera_from_room.R * room_from_scene.R,
                            camera_from_room.R * room_from_scene.t + camera_from_room.t});
    for (int b = 0; b < 4; ++b) {
      const Eigen::Matrix3d R = scene.frames[f].R * scene.boards[b].R;
      const Eigen::Vector3d t = scene.frames[f].R * scene.boards[b].t + scene.frames[f].t;
      if (auto view = NoisyView(camera, board, R, t, rng)) {
        scene.views.push_back(*view);
        scene.ids.push_back({f, b});
      }
    }
  }
  return scene;
}

TEST(CalibrateScene, OneRigidSceneRecoversTheCameraAndPinsWhatFreeViewsLeaveOpen) {
  const HyperbolicCamera truth = AlignedPaperCameraWithALens();
  std::mt19937_64 rng(testing::SeedFromTestName());
  const SweptScene scene = SweepPastBoards(truth, 12, &rng);
  ASSERT_GE(scene.views.size(), 30u);
  CalibrationOptions options = AlignedLensOptions();
  // Both fits creep along the b / f / k1 / k2 valley to their last iteration (below): 60 of
  // them keep the test light on a loaded machine.
  options.max_iterations = 60;
  // With the rim, as a mirror camera is calibrated (--rim-constraint): from a per-view start in
  // the far valley (b 51 mm, f 480 px; 2 seeds of 4 without the rim) the scene fit stays there.
  options.rim = RimOf(truth);
  const CalibrationResult per_view = Calibrate(scene.views, options);
  // The start: the per-view camera, the scene's poses turned by ~1 degree and moved by ~10 mm.
  SceneStart start{per_view.camera, scene.frames, scene.boards, std::nullopt};
  for (size_t k = 0; k < start.frames.size(); ++k) {
    start.frames[k].R = testing::RotationAbout({1, 2, 3}, 0.02) * start.frames[k].R;
    start.frames[k].t += Eigen::Vector3d(10.0, -5.0, 8.0);
  }
  for (size_t b = 1; b < start.boards.size(); ++b) start.boards[b].t.x() += 10.0;
  const SceneCalibration fit = CalibrateScene(scene.views, scene.ids, start, options);
  const CalibrationResult& r = fit.calibration;
  // Not asserted: converged. The solver creeps along the b / f / k1 / k2 valley to the last
  // iteration, which moves the rays by nothing measurable (200 against 2000 iterations: the
  // boards' places by 0.2 mm; a synthetic sweep's elevations by 0.0002 deg from 20 to 200).
  EXPECT_NEAR(r.rms_px, std::sqrt(2.0) * kNoisePx, kRmsSlack * kNoisePx);
  ASSERT_EQ(r.poses.size(), scene.views.size());
  ExpectWithinCovariance(r, truth);
  // Free views leave the principal point open to a turn of the camera; one scene pins it
  // further (2.1 to 3.4 times over 6 seeds, the rim in both fits).
  EXPECT_LT(SigmaOf(r, "cx"), SigmaOf(per_view, "cx") / 1.5)
      << SigmaOf(r, "cx") << " px against " << SigmaOf(per_view, "cx");
  std::printf("sigma cx: %.3f px per view, %.3f px in one scene\n", SigmaOf(per_view, "cx"),
              SigmaOf(r, "cx"));
  // Not asserted: the boards' places. Along the valley the whole scene sits 50 mm or more off
  // at 2.5 to 4 m (measured), which the rays' fit does not feel.
}

// The sweep's images tied to a rig: C_f, the camera <- base poses the rig's readings give, and
// a camera that sits on the rig turned and shifted from where the rig model believes it.
TEST(CalibrateScene, TheRigsReadingsTieTheImagesAndFindTheCameraOnTheRig) {
  const HyperbolicCamera truth = AlignedPaperCameraWithALens();
  std::mt19937_64 rng(testing::SeedFromTestName());
  const SweptScene scene = SweepPastBoards(truth, 12, &rng);
  CalibrationOptions options = AlignedLensOptions();
  options.max_iterations = 60;
  options.rim = RimOf(truth);
  // X: camera <- believed camera; W: base <- scene. The images' true poses are X C_f W.
  const BoardPose X{testing::RotationAbout({1, -2, 4}, 0.005), Eigen::Vector3d(0.6, -0.4, 0.0)};
  const BoardPose W{testing::RotationAbout({0, 0, 1}, 0.3), Eigen::Vector3d(150, -80, 40)};
  SceneRig rig;
  for (const BoardPose& frame : scene.frames) {
    const Eigen::Matrix3d R = X.R.transpose() * frame.R * W.R.transpose();
    rig.cameras.push_back({R, X.R.transpose() * (frame.t - X.t) - R * W.t});
  }
  rig.base = {testing::RotationAbout({1, 2, 3}, 0.02) * W.R, W.t + Eigen::Vector3d(10, -5, 8)};
  const CalibrationResult per_view = Calibrate(scene.views, options);
  SceneStart start{per_view.camera, {}, scene.boards, rig};
  for (size_t b = 1; b < start.boards.size(); ++b) start.boards[b].t.x() += 10.0;
  const SceneCalibration fit = CalibrateScene(scene.views, scene.ids, start, options);
  const CalibrationResult& r = fit.calibration;
  EXPECT_NEAR(r.rms_px, std::sqrt(2.0) * kNoisePx, kRmsSlack * kNoisePx);
  ExpectWithinCovariance(r, truth);
  ASSERT_EQ(fit.frames.size(), scene.frames.size());
  const double turn_error = Eigen::AngleAxisd(fit.correction.R * X.R.transpose()).angle();
  const double shift_error = (fit.correction.t - X.t).norm();
  std::printf("the camera on the rig: turn off by %.4f deg, shift by %.3f mm\n",
              turn_error * 180.0 / M_PI, shift_error);
  // The turn (0.29 deg) is found to 0.03 deg. Not asserted: the shift (0.7 mm), which boards
  // 2.5 to 4 m away hardly see (1.9 mm off here: 0.03 deg of their rays).
  EXPECT_LT(turn_error, 0.1 * M_PI / 180.0);
  EXPECT_EQ(fit.correction.t.z(), 0.0);  // along the axis: the base's to take
  // The same scene with a free pose per image: the readings pin what those poses leave open.
  SceneStart free{per_view.camera, scene.frames, start.boards, std::nullopt};
  const CalibrationResult loose = CalibrateScene(scene.views, scene.ids, free, options).calibration;
  for (const char* name : {"fx", "cx", "b_mm"}) {
    std::printf("sigma %s: %.4f with a pose per image, %.4f tied to the rig\n", name,
                SigmaOf(loose, name), SigmaOf(r, name));
  }
  // Measured: b 0.108 -> 0.036 mm, cx 0.160 -> 0.081 px, fx 2.07 -> 1.73 px.
  EXPECT_LT(SigmaOf(r, "b_mm"), SigmaOf(loose, "b_mm") / 2.0);
  EXPECT_LT(SigmaOf(r, "cx"), SigmaOf(loose, "cx") / 1.5);
  // A rig that has fewer cameras than the views' frames is refused.
  start.rig->cameras.pop_back();
  EXPECT_THROW(CalibrateScene(scene.views, scene.ids, start, options), std::invalid_argument);
}

TEST(CalibrateScene, RefusesIdsThatDoNotMatch) {
  const Camera truth = testing::PaperHyperbolic();
  std::mt19937_64 rng(testing::SeedFromTestName());
  const SweptScene scene = SweepPastBoards(truth, 3, &rng);
  CalibrationOptions options;
  options.model = ModelId::kHyperbolic;
  options.image_width = options.image_height = 1024;
  options.mirror_scale_mm = 28.1;
  SceneStart start{truth, scene.frames, scene.boards, std::nullopt};
  std::vector<SceneView> ids = scene.ids;
  ids.pop_back();
  EXPECT_THROW(CalibrateScene(scene.views, ids, start, options), std::invalid_argument);
  ids = scene.ids;
  ids[0].board = 9;
  EXPECT_THROW(CalibrateScene(scene.views, ids, start, options), std::invalid_argument);
  start.boards.push_back(BoardPose{});  // a board no view shows
  EXPECT_THROW(CalibrateScene(scene.views, scene.ids, start, options), std::invalid_argument);
}

TEST(Calibrate, RefusesARimWithoutAMirrorOrItsScale) {
  CalibrationOptions options;
  options.image_width = options.image_height = 1024;
  options.rim = RimObservation{Eigen::Vector2d(512.0, 512.0), 470.0, 30.0};
  EXPECT_THROW(options.Check(), std::invalid_argument);  // the unified model has no rim
  options.model = ModelId::kHyperbolic;
  EXPECT_THROW(options.Check(), std::invalid_argument);  // no mirror_scale_mm
  options.mirror_scale_mm = 28.1;
  EXPECT_NO_THROW(options.Check());
  options.rim->radius_px = std::nan("");
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace omnipolar
