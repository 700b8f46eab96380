#include "calibration/metric_scale.h"

#include <cmath>

#include "core/config.h"
#include "core/error.h"

namespace headfit {

void ScaleOptions::Check() const {
  CheckOption(method == "auto" || method == "rig" || method == "ipd" || method == "marker" ||
                  method == "free",
              "reconstruct.scale", "must be auto, rig, ipd, marker or free, not '" + method + "'");
  CheckOption(ipd_mm > 20 && ipd_mm < 120, "reconstruct.ipd_mm",
              "must be a plausible interpupillary distance in mm (20..120)");
  CheckOption(marker_size_mm > 0, "reconstruct.marker_size_mm", "must be > 0");
}

nlohmann::json ScaleResult::ToJson() const {
  return {{"method", method},
          {"scale", scale},
          {"metric", metric},
          {"units", metric ? "mm" : "arbitrary"},
          {"details", details}};
}

std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> EyeCentres(
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d) {
  auto centre = [&](int first) -> std::optional<Eigen::Vector3d> {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (int i = first; i < first + 6 && i < static_cast<int>(landmarks3d.size()); ++i) {
      if (landmarks3d[i]) {
        sum += *landmarks3d[i];
        ++count;
      }
    }
    // A mean of few contour points is biased towards one corner.
    if (count < 4) return std::nullopt;
    return sum / count;
  };
  const auto right = centre(36);  // iBUG 37-42: the subject's right eye
  const auto left = centre(42);   // iBUG 43-48
  if (!right || !left) return std::nullopt;
  return std::make_pair(*right, *left);
}

ScaleResult EstimateScale(const ScaleOptions& options, bool known_rig,
                          const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d) {
  ScaleResult result;
  result.method = options.method;
  if (result.method == "auto") result.method = known_rig ? "rig" : "free";
  if (result.method == "rig") {
    if (!known_rig) {
      throw InputError(
          "option 'reconstruct.scale': 'rig' needs known poses for every photo (intrinsics.json "
          "with camera_from_world beside the photos); use ipd, marker or free instead");
    }
    result.metric = true;
    result.details["source"] = "known camera poses";
    return result;
  }
  if (result.method == "free") {
    result.metric = known_rig;
    result.details["source"] = known_rig ? "known camera poses" : "none (SfM units)";
    return result;
  }
  if (result.method == "ipd") {
    const auto eyes = EyeCentres(landmarks3d);
    if (!eyes) {
      throw InputError(
          "option 'reconstruct.scale': 'ipd' needs both eyes triangulated (landmarks 37-48 seen "
          "in at least two registered views); check landmarks/landmarks.json or use free");
    }
    const double distance = (eyes->first - eyes->second).norm();
    if (!(distance > 0)) throw InputError("reconstruct.scale 'ipd': eye centres coincide");
    result.scale = options.ipd_mm / distance;
    result.metric = true;
    result.details = {{"ipd_mm", options.ipd_mm}, {"ipd_reconstruction_units", distance}};
    return result;
  }
  throw NotImplementedError(
      "option 'reconstruct.scale': 'marker' (ArUco board) is not implemented yet; use rig, ipd "
      "or free");
}

Eigen::Matrix4d ScaleCameraFromWorld(const Eigen::Matrix4d& camera_from_world, double scale) {
  Eigen::Matrix4d scaled = camera_from_world;
  scaled.topRightCorner<3, 1>() *= scale;
  return scaled;
}

}  // namespace headfit
