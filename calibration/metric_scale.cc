#include "calibration/metric_scale.h"

#include <cmath>
#include <map>
#include <opencv2/aruco.hpp>

#include "core/config.h"
#include "core/error.h"

namespace headfit {

const OptionSchema<ScaleOptions>& ScaleOptions::Schema() {
  using O = ScaleOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("reconstruct")
          .Text("scale", &O::method, {"auto", "rig", "ipd", "marker", "free"},
                "Metric scale: from a rig's known poses, the interpupillary distance, a printed "
                "ArUco marker, or none; auto = rig when every pose is known, else free.")
          .Number("ipd_mm", &O::ipd_mm, Range::Open(20, 120),
                  "Interpupillary distance for scale ipd, mm.")
          .Number("marker_size_mm", &O::marker_size_mm, Range::Above(0),
                  "Side of the printed marker for scale marker, mm.")
          .Text("marker_dictionary", &O::marker_dictionary, {},
                "The marker's OpenCV ArUco dictionary.");
  return schema;
}

void ScaleOptions::Check() const {
  Schema().CheckValues(*this);
  CheckOption(marker_dictionary.rfind("DICT_", 0) == 0, "reconstruct.marker_dictionary",
              "must be an OpenCV ArUco dictionary name such as DICT_4X4_50");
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
  throw std::logic_error("EstimateScale: 'marker' is handled by MarkerScale()");
}

namespace {

cv::Ptr<cv::aruco::Dictionary> Dictionary(const std::string& name) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> kNames = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
      {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL}};
  const auto it = kNames.find(name);
  if (it == kNames.end()) {
    throw InputError("option 'reconstruct.marker_dictionary': unknown ArUco dictionary '" + name +
                     "' (e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250, DICT_ARUCO_ORIGINAL)");
  }
  return cv::aruco::getPredefinedDictionary(it->second);
}

}  // namespace

std::vector<MarkerObservation> DetectArucoMarkers(const cv::Mat& image, int view,
                                                  const std::string& dictionary) {
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  // Sub-pixel corners: the scale is only as good as the corner positions.
  parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  cv::aruco::detectMarkers(image, Dictionary(dictionary), corners, ids, parameters);
  std::vector<MarkerObservation> observations;
  for (size_t m = 0; m < ids.size(); ++m) {
    MarkerObservation observation;
    observation.view = view;
    observation.marker_id = ids[m];
    for (int c = 0; c < 4; ++c) observation.corners[c] = {corners[m][c].x, corners[m][c].y};
    observations.push_back(observation);
  }
  return observations;
}

ScaleResult MarkerScale(const ScaleOptions& options, const std::vector<TriangulationView>& views,
                        const std::vector<MarkerObservation>& observations,
                        const TriangulationOptions& triangulation) {
  std::map<int, std::vector<const MarkerObservation*>> by_marker;
  for (const auto& o : observations) by_marker[o.marker_id].push_back(&o);
  double side_sum = 0;
  int side_count = 0;
  nlohmann::json markers = nlohmann::json::array();
  for (const auto& [id, seen] : by_marker) {
    std::array<Eigen::Vector3d, 4> corners;
    bool complete = true;
    for (int c = 0; c < 4 && complete; ++c) {
      std::vector<PointObservation> rays;
      for (const MarkerObservation* o : seen) rays.push_back({o->view, o->corners[c], 1.0});
      const TriangulatedPoint point = TriangulateRobust(views, rays, triangulation);
      complete = point.xyz.has_value();
      if (complete) corners[c] = *point.xyz;
    }
    if (!complete) continue;
    double sides = 0;
    for (int c = 0; c < 4; ++c) sides += (corners[c] - corners[(c + 1) % 4]).norm();
    side_sum += sides;
    side_count += 4;
    markers.push_back({{"id", id}, {"views", seen.size()}, {"mean_side", sides / 4}});
  }
  if (side_count == 0) {
    throw InputError(
        "option 'reconstruct.scale': 'marker' found no " + options.marker_dictionary +
        " marker in two registered photos; print the marker flat, keep it in view, check "
        "reconstruct.marker_dictionary, or use ipd or free");
  }
  ScaleResult result;
  result.method = "marker";
  result.scale = options.marker_size_mm / (side_sum / side_count);
  result.metric = true;
  result.details = {{"marker_size_mm", options.marker_size_mm},
                    {"dictionary", options.marker_dictionary},
                    {"markers", markers}};
  return result;
}

Eigen::Matrix4d ScaleCameraFromWorld(const Eigen::Matrix4d& camera_from_world, double scale) {
  Eigen::Matrix4d scaled = camera_from_world;
  scaled.topRightCorner<3, 1>() *= scale;
  return scaled;
}

}  // namespace headfit
