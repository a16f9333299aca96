// Python bindings of geometry/: the names and shapes of docs/design.md §3.
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/string_view.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <sstream>

#include "arrays.h"
#include "camera_objects.h"
#include "geometry/camera.h"
#include "geometry/check.h"
#include "geometry/conic.h"
#include "geometry/epipolar.h"
#include "geometry/essential.h"
#include "geometry/robust_essential.h"
#include "geometry/synthetic_scene.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;

// Batches smaller than this run with the GIL held: releasing it costs ~0.2 us.
constexpr Eigen::Index kReleaseGilFrom = 256;

Eigen::Matrix3d RcOrIdentity(const nb::object& Rc) {
  return Rc.is_none() ? Eigen::Matrix3d::Identity() : AsMatrix3(Rc, "Rc");
}

double RimOrNone(const std::optional<double>& rim_radius) {
  return rim_radius ? *rim_radius : kNoRim;
}

std::string Repr(const Camera& cam) {
  std::ostringstream out;
  out.precision(6);
  const auto& p = cam.mirror_params();
  switch (cam.model()) {
    case ModelId::kHyperbolic:
      out << "HyperbolicCamera(a=" << p[0] << ", b=" << p[1];
      break;
    case ModelId::kElliptic:
      out << "EllipticCamera(a=" << p[0] << ", b=" << p[1];
      break;
    case ModelId::kParabolic:
      out << "ParabolicCamera(b=" << p[0];
      break;
    case ModelId::kUnified:
      out << "UnifiedCamera(xi=" << p[0];
      break;
  }
  out << ", K=" << FormatMatrix(cam.K());
  if (cam.model() != ModelId::kUnified) out << ", Rc=" << FormatMatrix(cam.Rc());
  if (cam.rim_radius() != kNoRim) out << ", rim_radius=" << cam.rim_radius();
  if (cam.has_distortion()) {
    const RadTan& d = cam.distortion();
    out << ", distortion=(" << d[0] << ", " << d[1] << ", " << d[2] << ", " << d[3] << ")";
  }
  out << ")";
  return out.str();
}

// Properties return their arrays as new objects: nanobind's reference_internal policy for
// properties cannot apply to an array that owns its data.

// Applies a per-row camera call to (N, in) or (in,) points, releasing the GIL for the loop.
template <int kIn, int kOut, typename F>
OutArray MapPoints(nb::handle points, const char* name, F&& f) {
  const Points p = AsPoints(points, kIn, name);
  Eigen::Matrix<double, Eigen::Dynamic, kOut, Eigen::RowMajor> out;
  {
    nb::gil_scoped_release release;
    out = f(p.rows<kIn>());
  }
  return RowsToNumpy(out, p.single);
}

void BindCameras(nb::module_& m) {
  nb::class_<Camera>(m, "Camera",
                     "A central catadioptric camera (frame F at the effective viewpoint, z along "
                     "the mirror axis, lengths in mm, pixels u = column, v = row).")
      .def_prop_ro("model", [](const Camera& c) { return std::string(c.model_name()); })
      .def_prop_ro(
          "K", [](const Camera& c) { return nb::cast(MatrixToNumpy(c.K())); },
          "3x3 intrinsics (pixels), last row (0, 0, 1)")
      .def_prop_ro(
          "Rc", [](const Camera& c) { return nb::cast(MatrixToNumpy(c.Rc())); },
          "rotation of the camera relative to the mirror frame")
      .def_prop_ro(
          "rim_radius",
          [](const Camera& c) -> std::optional<double> {
            if (c.rim_radius() == kNoRim) return std::nullopt;
            return c.rim_radius();
          },
          "radius (mm) of the mirror rim about the axis, None when unbounded")
      .def_prop_ro(
          "mirror_params", [](const Camera& c) { return c.mirror_params(); },
          "mirror parameters in the model's order: (a, b), (a, b), (b,) or (xi,)")
      .def_prop_ro(
          "distortion",
          [](const Camera& c) {
            const RadTan& d = c.distortion();
            return nb::make_tuple(d[0], d[1], d[2], d[3]);
          },
          "lens distortion (k1, k2, p1, p2), OpenCV's radial-tangential; zeros for none. It "
          "acts on the lens's normalised coordinates (for the parabolic camera on the "
          "orthographic coordinates / b; for the unified model as cv2.omnidir)")
      .def_prop_ro("lens_scale", &Camera::lens_scale,
                   "what the lens point is divided by before the distortion: 1, or b (mm) for "
                   "the parabolic camera")
      .def(
          "undistort_pixels",
          [](const Camera& c, nb::handle u) {
            return MapPoints<2, 2>(u, "u",
                                   [&](const auto& rows) { return c.UndistortPixel(rows); });
          },
          "u"_a,
          "(N,2) real pixels -> (N,2) undistorted pixels (the same camera without its lens "
          "distortion: where epipolar_conic's conics are exact); NaN rows outside the lens's "
          "field. Identity without distortion.")
      .def(
          "distort_pixels",
          [](const Camera& c, nb::handle u) {
            return MapPoints<2, 2>(u, "u", [&](const auto& rows) { return c.DistortPixel(rows); });
          },
          "u"_a,
          "(N,2) undistorted pixels -> (N,2) real pixels (the inverse of undistort_pixels); NaN "
          "rows outside the lens's field.")
      .def(
          "project",
          [](const Camera& c, nb::handle X) {
            return MapPoints<3, 2>(X, "X", [&](const auto& rows) { return c.Project(rows); });
          },
          "X"_a,
          "(N,3) scene points in F (mm) -> (N,2) pixels, through the lens distortion; NaN rows "
          "where not imaged (or beyond the lens's fold).")
      .def(
          "mirror_point",
          [](const Camera& c, nb::handle X) {
            return MapPoints<3, 3>(X, "X", [&](const auto& rows) { return c.MirrorPoint(rows); });
          },
          "X"_a,
          "(N,3) scene points -> (N,3) reflecting mirror points m = lambda X; NaN rows "
          "where none (unified model: the unit sphere point).")
      .def(
          "backproject",
          [](const Camera& c, nb::handle u) {
            return MapPoints<2, 3>(u, "u", [&](const auto& rows) { return c.Backproject(rows); });
          },
          "u"_a,
          "(N,2) pixels -> (N,3) mirror points (the paper's x), through the lens distortion; "
          "NaN rows off the mirror or outside the lens's field.")
      .def(
          "bearing",
          [](const Camera& c, nb::handle u) {
            return MapPoints<2, 3>(u, "u", [&](const auto& rows) { return c.Bearing(rows); });
          },
          "u"_a,
          "(N,2) pixels -> (N,3) unit rays from F towards the scene, through the lens "
          "distortion; NaN rows where not imaged.")
      .def(
          "rim_pixels",
          [](const Camera& c, int samples) { return MatrixToNumpy(c.RimPixels(samples)); },
          "samples"_a = 360,
          "(M,2) real pixels of the mirror rim circle; empty when the mirror has no edge.")
      .def(
          "plane_conic",
          [](const Camera& c, nb::handle n) {
            return MatrixToNumpy(c.PlaneConic(AsVector3(n, "n")).normalized());
          },
          "n"_a,
          "Image conic (3,3, unit norm), in undistorted pixels, of the plane through F with "
          "normal n.")
      .def("__repr__", &Repr);

  nb::class_<HyperbolicCamera, Camera>(m, "HyperbolicCamera",
                                       "Hyperbolic mirror (Eq. 11) + perspective camera at F'.")
      .def(
          "__init__",
          [](HyperbolicCamera* self, double a, double b, nb::handle K, nb::object Rc,
             std::optional<double> rim_radius, nb::handle distortion) {
            new (self) HyperbolicCamera(a, b, AsMatrix3(K, "K"), RcOrIdentity(Rc),
                                        RimOrNone(rim_radius), DistortionArgument(distortion));
          },
          "a"_a, "b"_a, "K"_a, "Rc"_a = nb::none(), "rim_radius"_a = nb::none(),
          "distortion"_a = nb::none())
      .def_prop_ro("a", [](const Camera& c) { return c.mirror_params()[0]; })
      .def_prop_ro("b", [](const Camera& c) { return c.mirror_params()[1]; });

  nb::class_<EllipticCamera, Camera>(m, "EllipticCamera",
                                     "Elliptic mirror (Eq. 20, b < a) + perspective camera at F'.")
      .def(
          "__init__",
          [](EllipticCamera* self, double a, double b, nb::handle K, nb::object Rc,
             std::optional<double> rim_radius, nb::handle distortion) {
            new (self) EllipticCamera(a, b, AsMatrix3(K, "K"), RcOrIdentity(Rc),
                                      RimOrNone(rim_radius), DistortionArgument(distortion));
          },
          "a"_a, "b"_a, "K"_a, "Rc"_a = nb::none(), "rim_radius"_a = nb::none(),
          "distortion"_a = nb::none())
      .def_prop_ro("a", [](const Camera& c) { return c.mirror_params()[0]; })
      .def_prop_ro("b", [](const Camera& c) { return c.mirror_params()[1]; });

  nb::class_<ParabolicCamera, Camera>(
      m, "ParabolicCamera",
      "Parabolic mirror (Eq. 7) + orthographic camera; K affine, Rc a rotation about z.")
      .def(
          "__init__",
          [](ParabolicCamera* self, double b, nb::handle K, nb::object Rc,
             std::optional<double> rim_radius, nb::handle distortion) {
            new (self) ParabolicCamera(b, AsMatrix3(K, "K"), RcOrIdentity(Rc),
                                       RimOrNone(rim_radius), DistortionArgument(distortion));
          },
          "b"_a, "K"_a, "Rc"_a = nb::none(), "rim_radius"_a = nb::none(),
          "distortion"_a = nb::none())
      .def_prop_ro("b", [](const Camera& c) { return c.mirror_params()[0]; });

  nb::class_<UnifiedCamera, Camera>(m, "UnifiedCamera",
                                    "Unified sphere model (OpenCV omnidir convention): "
                                    "u = K [D(xs/(zs+xi), ys/(zs+xi)), 1], D the "
                                    "radial-tangential distortion (cv2.omnidir.projectPoints).")
      .def(
          "__init__",
          [](UnifiedCamera* self, double xi, nb::handle K, nb::handle distortion) {
            new (self) UnifiedCamera(xi, AsMatrix3(K, "K"), DistortionArgument(distortion));
          },
          "xi"_a, "K"_a, "distortion"_a = nb::none())
      .def_prop_ro("xi", [](const Camera& c) { return c.mirror_params()[0]; });
}

void BindModelList(nb::module_& m) {
  m.def(
      "camera_models",
      [] {
        std::vector<std::string> names;
        for (ModelId id : kModelIds) names.emplace_back(ModelName(id));
        return names;
      },
      "The camera model names, in the library's order (the one list of models).");
  m.def(
      "camera_model_parameters",
      [] {
        nb::dict out;
        for (ModelId id : kModelIds) {
          VisitModel(id, [&](auto model) {
            nb::list names;
            for (std::string_view name : decltype(model)::kParamNames) names.append(name);
            out[std::string(decltype(model)::kName).c_str()] = nb::tuple(names);
          });
        }
        return out;
      },
      "{model: (parameter names in the model's order, unit in the name)}.");
}

void BindEssential(nb::module_& m) {
  m.def(
      "essential_from_motion",
      [](nb::handle R, nb::handle t) {
        return MatrixToNumpy(EssentialFromMotion(AsMatrix3(R, "R"), AsVector3(t, "t")));
      },
      "R"_a, "t"_a, "E = R [t]x for X2 = R (X1 - t); t is camera 2's centre in F1 (mm).");

  m.def(
      "estimate_essential",
      [](nb::handle x1, nb::handle x2) {
        const Points p1 = AsPoints(x1, 3, "x1"), p2 = AsPoints(x2, 3, "x2");
        // Releasing the GIL costs more than a small estimate takes.
        std::optional<nb::gil_scoped_release> release;
        if (p1.n > kReleaseGilFrom) release.emplace();
        const Eigen::Matrix3d E = EstimateEssential(p1.rows<3>(), p2.rows<3>());
        release.reset();
        return MatrixToNumpy(E);
      },
      "x1"_a, "x2"_a,
      "The paper's linear estimate of E from >= 8 pairs of (N,3) mirror points or bearings: "
      "total least squares on unit bearings, projected onto essential matrices; unit norm.");

  m.def(
      "select_motion",
      [](nb::handle E, nb::handle x1, nb::handle x2) {
        const Points p1 = AsPoints(x1, 3, "x1"), p2 = AsPoints(x2, 3, "x2");
        int votes = 0;
        const Motion motion = SelectMotion(AsMatrix3(E, "E"), p1.rows<3>(), p2.rows<3>(), &votes);
        return nb::make_tuple(MatrixToNumpy(motion.R), ToNumpy(motion.t, {3}), votes);
      },
      "E"_a, "x1"_a, "x2"_a,
      "(R, unit t, votes): the decomposition of E under which most bearing pairs lie in front "
      "of both cameras.");

  m.def(
      "estimate_essential_robust",
      [](nb::handle u1, nb::handle u2, const Camera& cam1, const Camera& cam2, double threshold_px,
         double confidence, int max_iterations, std::uint64_t seed, const std::string& solver,
         bool sequential_test) -> nb::object {
        const Points p1 = AsPoints(u1, 2, "u1"), p2 = AsPoints(u2, 2, "u2");
        RansacOptions options;
        if (solver == "5pt") {
          options.solver = MinimalSolver::kFivePoint;
        } else if (solver == "8pt") {
          options.solver = MinimalSolver::kEightPoint;
        } else {
          ThrowInvalid("solver must be \"5pt\" or \"8pt\", got \"" + solver + "\"");
        }
        options.sequential_test = sequential_test;
        options.threshold_px = threshold_px;
        options.confidence = confidence;
        options.max_iterations = max_iterations;
        options.min_iterations = std::min(options.min_iterations, max_iterations);
        options.seed = seed;
        std::optional<RobustEssential> r;
        {
          nb::gil_scoped_release release;
          r = EstimateEssentialRansac(p1.rows<2>(), p2.rows<2>(), cam1, cam2, options);
        }
        if (!r) {
          ThrowInvalid(
              "no essential matrix has 8 inliers: too few pairs on the mirrors agree "
              "(mostly outliers, or degenerate motion)");
        }
        nb::dict out;
        out["E"] = MatrixToNumpy(r->E);
        out["R"] = MatrixToNumpy(r->motion.R);
        out["t"] = ToNumpy(r->motion.t, {3});
        out["inliers"] = nb::module_::import_("numpy").attr("array")(r->inliers, "bool");
        out["num_inliers"] = r->num_inliers;
        out["residuals_px"] =
            ToNumpy(r->residuals_px, {static_cast<size_t>(r->residuals_px.size())});
        out["iterations"] = r->iterations;
        out["hypotheses"] = r->hypotheses;
        out["models_scored"] = r->models_scored;
        out["depth_votes"] = r->depth_votes;
        return out;
      },
      "u1"_a, "u2"_a, "cam1"_a, "cam2"_a, "threshold_px"_a = 2.0, "confidence"_a = 0.999,
      "max_iterations"_a = 10000, "seed"_a = 0, "solver"_a = "5pt", "sequential_test"_a = true,
      "Robust E from (N,2) pixel pairs: RANSAC with local optimisation over bearings, scored by "
      "the larger distance (px) of each pair from its two epipolar conics. solver: \"5pt\" "
      "(minimal, up to 10 E a sample) or \"8pt\" (linear); sequential_test: Wald's SPRT "
      "before the full score. Returns a dict: E, R, t (unit), inliers (bool), num_inliers, "
      "residuals_px, iterations (samples), hypotheses (E solved), models_scored (E that passed "
      "the SPRT), depth_votes.");

  m.def(
      "decompose_essential",
      [](nb::handle E) {
        std::vector<std::pair<OutArray, OutArray>> out;
        for (const Motion& motion : DecomposeEssential(AsMatrix3(E, "E"))) {
          out.emplace_back(MatrixToNumpy(motion.R), ToNumpy(motion.t, {3}));
        }
        return out;
      },
      "E"_a, "The four (R, unit t) with E ~ R [t]x.");
}

std::optional<Motion> OptionalMotion(const nb::object& R, const nb::object& t) {
  if (R.is_none() != t.is_none()) ThrowInvalid("pass both R and t, or neither");
  if (R.is_none()) return std::nullopt;
  return Motion{AsMatrix3(R, "R"), AsVector3(t, "t")};
}

void BindEpipolar(nb::module_& m) {
  m.def(
      "epipolar_conic",
      [](nb::handle E, nb::handle u1, const Camera& cam1, const Camera& cam2) {
        const Eigen::Matrix3d e = AsMatrix3(E, "E");
        const Points p = AsPoints(u1, 2, "u1");
        double* out = nullptr;
        OutArray conics =
            p.single ? NewArray({3, 3}, &out) : NewArray({static_cast<size_t>(p.n), 3, 3}, &out);
        std::optional<nb::gil_scoped_release> release;
        if (p.n > kReleaseGilFrom) release.emplace();
        EpipolarConics(e, p.rows<2>(), cam1, cam2, out);
        return conics;
      },
      "E"_a, "u1"_a, "cam1"_a, "cam2"_a,
      "Epipolar conic(s) A2 in image 2 of pixel(s) u1 of image 1: u2^T A2 u2 = 0, symmetric, "
      "unit Frobenius norm. u1 (2,) -> (3,3); (N,2) -> (N,3,3); NaN where u1 is not imaged. "
      "u1 is a real pixel; A2 is the paper's exact conic in image 2's UNDISTORTED pixels (a "
      "distorted conic is no conic): measure a real pixel u2 with "
      "conic_distance(A2, cam2.undistort_pixels(u2)), draw with epipolar_arc.");

  m.def(
      "epipoles",
      [](nb::handle E, const Camera& cam1, const Camera& cam2) {
        const Epipoles e = ComputeEpipoles(AsMatrix3(E, "E"), cam1, cam2);
        return std::make_pair(MatrixToNumpy(e.image1), MatrixToNumpy(e.image2));
      },
      "E"_a, "cam1"_a, "cam2"_a,
      "(e1, e2), each (2,2): the images of +d and -d, d the null vector of E for that image "
      "(t for image 1, R t for image 2, sign chosen so its largest component is positive). "
      "Real (distorted) pixels; NaN rows where a direction is not imaged.");

  m.def(
      "epipolar_arc",
      [](nb::handle E, nb::handle u1, const Camera& cam1, const Camera& cam2, nb::object R,
         nb::object t, int samples) {
        const RowMatrixX2d arc = EpipolarArc(AsMatrix3(E, "E"), AsVector2(u1, "u1"), cam1, cam2,
                                             OptionalMotion(R, t), samples);
        return MatrixToNumpy(arc);
      },
      "E"_a, "u1"_a, "cam1"_a, "cam2"_a, "R"_a = nb::none(), "t"_a = nb::none(), "samples"_a = 256,
      "(M,2) polyline along the epipolar conic of u1, in real (distorted) pixels (NaN rows "
      "separate pieces). With the "
      "motion (R, t) the physical arc, from the epipole of camera 1's centre to the image of "
      "the point at infinity; without it the imaged part of the whole conic.");

  m.def(
      "conic_kind",
      [](nb::handle A, double rtol) {
        return std::string(ConicKindName(ClassifyConic(AsMatrix3(A, "A"), rtol)));
      },
      "A"_a, "rtol"_a = kConicTolerance,
      "'ellipse' | 'hyperbola' | 'parabola' | 'line' | 'empty' (no real curve, or one real "
      "point); tolerances are relative to the conic's own scale.");

  m.def(
      "conic_distance",
      [](nb::handle A, nb::handle u) -> nb::object {
        const Eigen::Matrix3d a = AsMatrix3(A, "A");
        const Points p = AsPoints(u, 2, "u");
        const Eigen::VectorXd d = ConicDistance(a, p.rows<2>());
        if (p.single) return nb::cast(d(0));
        return nb::cast(ToNumpy(d, {static_cast<size_t>(d.size())}));
      },
      "A"_a, "u"_a,
      "Pixel distance of each point u (N,2) from the conic A: first-order geometric "
      "(Sampson) distance, exact for lines and double lines.");
}

void BindSyntheticScene(nb::module_& m) {
  m.def(
      "synthetic_scene",
      [](const Camera& cam1, const Camera& cam2, nb::handle R, nb::handle t, int num_points,
         double noise_px, double outlier_fraction, std::uint64_t seed, double min_distance_mm,
         double max_distance_mm, std::optional<std::pair<int, int>> image_size) {
        SceneOptions options;
        options.num_points = num_points;
        options.noise_px = noise_px;
        options.outlier_fraction = outlier_fraction;
        options.seed = seed;
        options.min_distance_mm = min_distance_mm;
        options.max_distance_mm = max_distance_mm;
        if (image_size) {
          options.image_width_px = image_size->first;
          options.image_height_px = image_size->second;
        }
        const Motion motion{AsMatrix3(R, "R"), AsVector3(t, "t")};
        const SyntheticScene s = MakeSyntheticScene(cam1, cam2, motion, options);
        nb::dict out;
        out["R"] = MatrixToNumpy(s.motion.R);
        out["t"] = ToNumpy(s.motion.t, {3});
        out["X1"] = MatrixToNumpy(s.X1);
        out["u1"] = MatrixToNumpy(s.u1);
        out["u2"] = MatrixToNumpy(s.u2);
        out["u1_true"] = MatrixToNumpy(s.u1_true);
        out["u2_true"] = MatrixToNumpy(s.u2_true);
        std::vector<bool> inlier(s.inlier.data(), s.inlier.data() + s.inlier.size());
        out["inlier"] = nb::module_::import_("numpy").attr("array")(inlier, "bool");
        return out;
      },
      "cam1"_a, "cam2"_a, "R"_a, "t"_a, "num_points"_a = 100, "noise_px"_a = 0.0,
      "outlier_fraction"_a = 0.0, "seed"_a = 0, "min_distance_mm"_a = 1000.0,
      "max_distance_mm"_a = 5000.0, "image_size"_a = nb::none(),
      "A two-view scene with ground truth: points around camera 1 imaged by both cameras "
      "(X2 = R (X1 - t)) inside image_size (w, h) px when given, Gaussian pixel noise and "
      "outliers in u2. Returns a dict of arrays: "
      "R, t, X1, u1, u2 (observed), u1_true, u2_true, inlier.");
}

}  // namespace

void BindGeometry(nb::module_& m) {
  BindCameras(m);
  BindModelList(m);
  BindEssential(m);
  BindEpipolar(m);
  BindSyntheticScene(m);
}

}  // namespace omnipolar::python
