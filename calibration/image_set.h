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
#include "core/file_format.h"

namespace headfit {

extern const FileFormat kImagesFormat;  // headfit-images/1

struct PhotoInfo {
  std::string name;            // file name, unique within the set
  std::filesystem::path path;  // absolute, upright pixels, inside ImageSet::image_dir
  // The user's file (differs from `path` for a photo stored turned); its
  // annotations (.pts) lie beside it.
  std::filesystem::path source_path;
  int width = 0;
  int height = 0;
  std::optional<double> focal_px;  // from EXIF or the sidecar
  // Full pinhole intrinsics when the sidecar gives fx, fy, cx, cy.
  std::optional<CameraIntrinsics> intrinsics;
  // Known pose (known-rig mode), when the sidecar gives it.
  std::optional<Eigen::Matrix4d> camera_from_world;
  // SHA-256 of the user's file as ingest read it (empty in older files).
  std::string sha256;
  // What EXIF says of the camera (empty / nullopt when it says nothing).
  std::string camera_make;
  std::string camera_model;
  std::optional<double> exif_focal_mm;
};

struct ImageSet {
  std::filesystem::path photos_dir;  // the user's photo folder
  // The one folder holding every photo upright under its name (the photo
  // folder, or ingest's upright copies when a photo was stored turned).
  std::filesystem::path image_dir;
  std::vector<PhotoInfo> images;

  bool AllPosesKnown() const;  // every image has intrinsics and a pose
  const PhotoInfo* Find(const std::string& name) const;
};

// Whether the photos look like one camera at one zoom setting: the same
// pixel size, and the same EXIF make, model and focal length (all absent
// counts as the same), and the same sidecar intrinsics where given.
// `reason` says what decided it, for the manifest and the log.
struct CameraSharing {
  bool shared = true;
  std::string reason;
};
CameraSharing PhotosShareOneCamera(const ImageSet& images);

// Throws InputError naming the first photo whose file no longer has the
// bytes ingest read (replaced or edited while a run used it), so that no
// stage mixes two versions of a photo set.
void CheckPhotosUnchanged(const ImageSet& images);

// Reads images.json; throws InputError naming the file and the entry, or
// the file and both tags for another kind of file or a newer version.
ImageSet ReadImageSet(const std::filesystem::path& path);

// A 4x4 matrix from JSON rows (list of 4 lists of 4 numbers) and back.
Eigen::Matrix4d Matrix4dFromJson(const nlohmann::json& json, const std::string& source);
nlohmann::json Matrix4dToJson(const Eigen::Matrix4d& matrix);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_IMAGE_SET_H_
