#include "capture/sim/sim_truth.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "capture/sim/mirror_optics.h"

namespace omnipolar::capture {
namespace {

constexpr int kRimChecks = 72;  // rim points checked against the frame and the fold

Status Invalid(const std::string& message) { return Status(ErrorCode::kInvalidArgument, message); }

std::string Format(const Eigen::VectorXd& v) {
  std::ostringstream out;
  for (Eigen::Index i = 0; i < v.size(); ++i) out << (i ? "," : "") << v[i];
  return out.str();
}

bool Inside(const Eigen::Vector2d& u, int width, int height) {
  return u.x() >= -0.5 && u.y() >= -0.5 && u.x() <= width - 0.5 && u.y() <= height - 0.5;
}

// The lens centre must stay on the camera's side of the mirror's sheet (outside the mirror's
// solid for the hyperbola, inside the ellipsoid but below its mirror half for the ellipse).
bool OnCameraSide(const Camera& camera, const Eigen::Vector3d& c) {
  const double a = camera.mirror_params()[0], b = camera.mirror_params()[1];
  const double rho2 = c.x() * c.x() + c.y() * c.y();
  if (camera.model() == ModelId::kHyperbolic) {
    const double e = std::hypot(a, b);
    const double w = c.z() + e;
    return w < 0.0 || w * w / (a * a) - rho2 / (b * b) < 1.0;
  }
  const double e = std::sqrt(a * a - b * b);
  const double w = c.z() + e;
  return w < 0.0 && w * w / (a * a) + rho2 / (b * b) < 1.0;
}

}  // namespace

bool SimTruth::exact() const {
  return offset_mm.isZero(0.0) && tilt_rad.isZero(0.0) && IsZero(distortion) && !camera &&
         camera_radius_mm == 0.0;
}

double DefaultCameraRadiusMm(const Camera& camera) {
  const double a = camera.mirror_params()[0], b = camera.mirror_params()[1];
  const double e =
      camera.model() == ModelId::kElliptic ? std::sqrt(a * a - b * b) : std::hypot(a, b);
  return 2.0 * e * std::tan(kDefaultReflectionHalfAngleDeg * M_PI / 180.0);
}

const Camera& TrueBaseCamera(const SimTruth& truth, const Camera& believed) {
  return truth.camera ? *truth.camera : believed;
}

RadTan TrueDistortion(const SimTruth& truth, const Camera& base) {
  return IsZero(truth.distortion) ? base.distortion() : truth.distortion;
}

Result<Eigen::VectorXd> ParseNumberList(const std::string& key, const std::string& text, int n) {
  Eigen::VectorXd values(n);
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int i = 0; i < n; ++i) {
    double v = 0.0;
    const auto [next, error] = std::from_chars(p, end, v);
    const bool last = i == n - 1;
    if (error != std::errc() || !std::isfinite(v) || (last ? next != end : *next != ',')) {
      return Invalid("sim:// parameter " + key + "=" + text + ": expected " + std::to_string(n) +
                     " finite numbers separated by commas");
    }
    values[i] = v;
    p = next + (last ? 0 : 1);
  }
  return values;
}

Status CheckSimTruth(const SimTruth& truth, const Camera& believed, int width, int height) {
  if (truth.exact()) return Status::Ok();
  const Camera& camera = TrueBaseCamera(truth, believed);
  const std::string where =
      truth.camera ? "the camera of camera=" + truth.camera_file : "the sim's camera";
  if (camera.model() != ModelId::kHyperbolic && camera.model() != ModelId::kElliptic) {
    return Invalid(
        "sim:// parameters offset_mm, tilt_deg, distortion and camera need a "
        "hyperbolic or elliptic camera (a perspective lens at F'); " +
        where + " is " + std::string(camera.model_name()));
  }
  if (!(camera.rim_radius() < kNoRim)) {
    return Invalid(
        "sim:// parameters offset_mm, tilt_deg, distortion and camera need a camera "
        "with a rim; " +
        where + " has none");
  }
  if (!truth.offset_mm.allFinite()) {
    return Invalid("sim:// parameter offset_mm=" + Format(truth.offset_mm) + ": must be finite");
  }
  for (int i = 0; i < 2; ++i) {
    if (!(std::abs(truth.tilt_rad[i]) * 180.0 / M_PI < kMaxSimTiltDeg)) {
      return Invalid("sim:// parameter tilt_deg=" + Format(truth.tilt_rad * 180.0 / M_PI) +
                     ": each tilt must be below " + std::to_string(int(kMaxSimTiltDeg)) +
                     " deg (a larger one is not a misalignment)");
    }
  }
  for (double d : truth.distortion) {
    if (!std::isfinite(d)) return Invalid("sim:// parameter distortion: must be finite");
  }
  const MirrorOptics optics(camera, truth);
  const std::string offset = "sim:// parameter offset_mm=" + Format(truth.offset_mm);
  if (!OnCameraSide(camera, optics.center())) {
    return Invalid(offset + ": the lens centre would be behind the mirror's surface");
  }
  Eigen::Vector2d u;
  if (!optics.PixelOf(optics.MirrorPointAt(0.0, 0.0), &u) || !Inside(u, width, height)) {
    return Invalid(offset + " with tilt_deg=" + Format(truth.tilt_rad * 180.0 / M_PI) +
                   ": the mirror's vertex leaves the " + std::to_string(width) + " x " +
                   std::to_string(height) + " frame (the mirror is lost from view)");
  }
  int imaged = 0, folded = 0;
  for (int k = 0; k < kRimChecks; ++k) {
    const Eigen::Vector3d m =
        optics.MirrorPointAt(optics.rim_radius_mm(), 2 * M_PI * k / kRimChecks);
    Eigen::Vector2d rim_px;
    if (!optics.PixelOf(m, &rim_px)) {
      ++folded;
      continue;
    }
    imaged += Inside(rim_px, width, height);
  }
  if (folded > 0 && !IsZero(TrueDistortion(truth, camera))) {
    return Invalid(
        "sim:// parameter distortion: the lens folds over (is not one-to-one) "
        "inside the mirror's rim; smaller coefficients are needed");
  }
  if (folded > 0) return Invalid(offset + ": part of the rim is behind the lens");
  if (2 * imaged < kRimChecks) {
    return Invalid(offset + " with tilt_deg=" + Format(truth.tilt_rad * 180.0 / M_PI) +
                   ": more than half of the rim leaves the frame (the mirror is lost from view)");
  }
  return Status::Ok();
}

Result<std::shared_ptr<const Camera>> ReadCameraRecord(const std::string& path, RadTan* distortion,
                                                       Eigen::Vector2i* image_size) {
  const std::string where = "sim:// parameter camera=" + path;
  std::ifstream file(path);
  if (!file) return Invalid(where + ": cannot open the file");
  nlohmann::json record;
  try {
    record = nlohmann::json::parse(file);
  } catch (const nlohmann::json::exception& e) {
    return Invalid(where + ": not JSON (" + e.what() + ")");
  }
  auto field = [&](const char* name) -> const nlohmann::json* {
    return record.is_object() && record.contains(name) ? &record[name] : nullptr;
  };
  const nlohmann::json* format = field("format");
  const nlohmann::json* version = field("version");
  if (!format || *format != "omnipolar-camera" || !version || *version != 1) {
    return Invalid(where +
                   ": not an omnipolar camera record of version 1 (\"format\": "
                   "\"omnipolar-camera\", \"version\": 1)");
  }
  try {
    const std::string model = record.at("model").get<std::string>();
    const nlohmann::json& parameters = record.at("parameters");
    Eigen::Matrix3d K, Rc;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        K(r, c) = record.at("K").at(r).at(c).get<double>();
        Rc(r, c) = record.at("Rc").at(r).at(c).get<double>();
      }
    }
    const nlohmann::json& d = record.at("distortion");
    if (d.at("model") != "radtan")
      return Invalid(where + ": field distortion.model must be radtan");
    *distortion = {d.at("k1").get<double>(), d.at("k2").get<double>(), d.at("p1").get<double>(),
                   d.at("p2").get<double>()};
    const nlohmann::json& rim = record.at("rim_radius_mm");
    const double rim_radius = rim.is_null() ? kNoRim : rim.get<double>();
    const nlohmann::json& size = record.at("image_size_px");
    *image_size = size.is_null() ? Eigen::Vector2i::Zero()
                                 : Eigen::Vector2i(size.at(0).get<int>(), size.at(1).get<int>());
    const double a = parameters.at("a_mm").get<double>(), b = parameters.at("b_mm").get<double>();
    if (model == "hyperbolic") {
      return std::shared_ptr<const Camera>(
          std::make_shared<HyperbolicCamera>(a, b, K, Rc, rim_radius));
    }
    if (model == "elliptic") {
      return std::shared_ptr<const Camera>(
          std::make_shared<EllipticCamera>(a, b, K, Rc, rim_radius));
    }
    return Invalid(where + ": field model is " + model +
                   "; the sim's true camera must be hyperbolic or elliptic");
  } catch (const nlohmann::json::exception& e) {
    return Invalid(where + ": a field is missing or of the wrong type (" + e.what() + ")");
  } catch (const std::invalid_argument& e) {
    return Invalid(where + ": " + e.what());
  }
}

}  // namespace omnipolar::capture
