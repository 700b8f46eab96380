// Metric scale of a reconstruction. SfM is only defined up to a similarity;
// the scale is fixed by a known rig, a known interpupillary distance, a
// printed ArUco marker, or left free for the later stages.
#ifndef HEADFIT_CALIBRATION_METRIC_SCALE_H_
#define HEADFIT_CALIBRATION_METRIC_SCALE_H_

#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/triangulation.h"
#include "core/options.h"

namespace headfit {

struct ScaleOptions {
  // "auto" (rig when every pose is known, else free), "rig", "ipd",
  // "marker" or "free".
  std::string method = "auto";
  // Interpupillary distance in mm for "ipd".
  double ipd_mm = 63.0;
  // Side length in mm of the printed marker for "marker".
  double marker_size_mm = 50.0;
  // OpenCV ArUco dictionary of the marker, e.g. "DICT_4X4_50".
  std::string marker_dictionary = "DICT_4X4_50";

  static const OptionSchema<ScaleOptions>& Schema();  // section "reconstruct"
  void Check() const;
};

struct ScaleResult {
  std::string method;   // the one used ("auto" resolved)
  double scale = 1.0;   // world_new = scale * world_sfm
  bool metric = false;  // true when the world is in mm afterwards
  nlohmann::json details = nlohmann::json::object();

  nlohmann::json ToJson() const;
};

// Eye centres from 3D landmarks (0-based 36..41 and 42..47, i.e. iBUG 37-42
// and 43-48); nullopt when fewer than 4 points of an eye are known.
std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> EyeCentres(
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d);

// Decides the scale for auto, rig, ipd and free. `known_rig`: the poses came
// from the user (metric). Throws InputError when the chosen method cannot work
// on this input; "marker" goes through MarkerScale() instead.
ScaleResult EstimateScale(const ScaleOptions& options, bool known_rig,
                          const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d);

// The four corners of one ArUco marker seen in one view (OpenCV's order:
// clockwise from the top-left of the printed marker).
struct MarkerObservation {
  int view = 0;
  int marker_id = 0;
  std::array<Eigen::Vector2d, 4> corners;
};

// Detects the markers of `dictionary` in a photo (OpenCV contrib aruco).
// Throws InputError naming the option for an unknown dictionary.
std::vector<MarkerObservation> DetectArucoMarkers(const cv::Mat& image, int view,
                                                  const std::string& dictionary);

// Scale from markers of known size: each corner is triangulated from the
// views that saw it and the scale is marker_size_mm over the mean side
// length. Throws InputError when no marker is seen in two views.
ScaleResult MarkerScale(const ScaleOptions& options, const std::vector<TriangulationView>& views,
                        const std::vector<MarkerObservation>& observations,
                        const TriangulationOptions& triangulation);

// Scaling the world by s: points are multiplied by s and so is each
// camera_from_world translation (x_cam' = s * x_cam keeps the images fixed).
Eigen::Matrix4d ScaleCameraFromWorld(const Eigen::Matrix4d& camera_from_world, double scale);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_METRIC_SCALE_H_
