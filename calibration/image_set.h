// The photo list the ingest stage writes (WORK_DIR/ingest/images.json,
// format "headfit-images/1"), as the calibration stages read it.
#ifndef HEADFIT_CALIBRATION_IMAGE_SET_H_
#define HEADFIT_CALIBRATION_IMAGE_SET_H_

#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/colmap_model.h"

namespace headfit {

struct PhotoInfo {
  std::string name;            // file name, unique within the set
  std::filesystem::path path;  // absolute
  int width = 0;
  int height = 0;
  std::optional<double> focal_px;  // from EXIF or the sidecar
  // Full pinhole intrinsics when the sidecar gives fx, fy, cx, cy.
  std::optional<CameraIntrinsics> intrinsics;
  // Known pose (known-rig mode), when the sidecar gives it.
  std::optional<Eigen::Matrix4d> camera_from_world;
};

struct ImageSet {
  std::filesystem::path photos_dir;
  std::vector<PhotoInfo> images;

  bool AllPosesKnown() const;  // every image has intrinsics and a pose
  const PhotoInfo* Find(const std::string& name) const;
};

// Reads images.json; throws InputError naming the file and the entry.
ImageSet ReadImageSet(const std::filesystem::path& path);

// A 4x4 matrix from JSON rows (list of 4 lists of 4 numbers) and back.
Eigen::Matrix4d Matrix4dFromJson(const nlohmann::json& json, const std::string& source);
nlohmann::json Matrix4dToJson(const Eigen::Matrix4d& matrix);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_IMAGE_SET_H_
