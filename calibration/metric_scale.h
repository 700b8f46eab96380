// Metric scale of a reconstruction. SfM is only defined up to a similarity;
// the scale is fixed by a known rig, a known interpupillary distance, a
// printed ArUco marker, or left free for the later stages.
#ifndef HEADFIT_CALIBRATION_METRIC_SCALE_H_
#define HEADFIT_CALIBRATION_METRIC_SCALE_H_

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace headfit {

struct ScaleOptions {
  // "auto" (rig when every pose is known, else free), "rig", "ipd",
  // "marker" or "free".
  std::string method = "auto";
  // Interpupillary distance in mm for "ipd".
  double ipd_mm = 63.0;
  // Side length in mm of the printed marker for "marker".
  double marker_size_mm = 50.0;

  void Check() const;
};

struct ScaleResult {
  std::string method;  // the one used ("auto" resolved)
  double scale = 1.0;  // world_new = scale * world_sfm
  bool metric = false; // true when the world is in mm afterwards
  nlohmann::json details = nlohmann::json::object();

  nlohmann::json ToJson() const;
};

// Eye centres from 3D landmarks (0-based 36..41 and 42..47, i.e. iBUG 37-42
// and 43-48); nullopt when fewer than 4 points of an eye are known.
std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> EyeCentres(
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d);

// Decides the scale. `known_rig`: the poses came from the user (metric).
// Throws InputError when the chosen method cannot work on this input, and
// NotImplementedError for "marker".
ScaleResult EstimateScale(const ScaleOptions& options, bool known_rig,
                          const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d);

// Scaling the world by s: points are multiplied by s and so is each
// camera_from_world translation (x_cam' = s * x_cam keeps the images fixed).
Eigen::Matrix4d ScaleCameraFromWorld(const Eigen::Matrix4d& camera_from_world, double scale);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_METRIC_SCALE_H_
