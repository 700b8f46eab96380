// The reconstruct stage's geometry files, WORK/reconstruct/cameras.json
// ("headfit-cameras/1") and WORK/reconstruct/landmarks3d.json
// ("headfit-landmarks3d/1"): one value struct, one reader and one writer
// each, so that the reconstruct stage that writes them and calibrate, fit,
// the report and the quality figures that read them agree on one schema.
//
// They live in headfit_calibrate (the lowest calibration library, needing only
// headfit_core) because calibrate's engine reads them and headfit_calibration
// (reconstruct) links headfit_calibrate, not the other way round; the
// pipeline links both. Hence plain fields here, not calibration/'s
// CameraIntrinsics or ScaleResult.
//
// Readers check the format tag and version (core/file_format.h) and every
// required field, throwing InputError naming the file, the entry and the
// field. Writers write atomically and exactly the keys reconstruct always
// wrote, so files round-trip byte for byte.
#ifndef HEADFIT_CALIBRATION_RECONSTRUCT_FILES_H_
#define HEADFIT_CALIBRATION_RECONSTRUCT_FILES_H_

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/file_format.h"

namespace headfit {

extern const FileFormat kCamerasFormat;      // headfit-cameras/1
extern const FileFormat kLandmarks3dFormat;  // headfit-landmarks3d/1

// One photo of cameras.json. An unregistered photo has only `registered`
// (false); the other fields are meaningful when it is true.
struct CameraEntry {
  bool registered = false;
  // Pinhole + OpenCV distortion, 0-based pixel centres (headfit convention).
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
  // Stored as reconstruct computed it (not derived again on write, which
  // could differ in the last bit); on read of a file without it, derived.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  // Which COLMAP camera the photo used: diagnostics, optional on read.
  std::optional<std::string> colmap_camera_model;
  std::optional<int> colmap_camera_id;
  std::optional<int> num_observations;

  bool operator==(const CameraEntry& other) const;
};

struct CamerasFile {
  std::string pixel_convention = "0-based pixel centres (COLMAP's cx, cy minus 0.5)";
  std::string mode = "sfm";  // "sfm" or "known-rig"
  // By photo name; the JSON object's (sorted) order is this map's order.
  std::map<std::string, CameraEntry> images;
  int num_images = 0;
  int num_registered = 0;
  std::vector<std::string> unregistered;
  int num_points = 0;
  double mean_reprojection_error = 0;  // NaN is written (and read) as null
  // Reconstruct's records, shown by the report as they are: whether the
  // landmarks were tracks of the SfM, whether photos shared one camera, and
  // the metric scale (ScaleResult::ToJson: method, scale, metric, ...).
  nlohmann::json landmark_tracks;
  nlohmann::json camera_sharing;
  nlohmann::json scale;
  std::string colmap_model;  // COLMAP's sparse model folder

  // Whether world units are millimetres: scale.metric, or for files that
  // lack it a scale method other than "free".
  bool Metric() const;
  bool operator==(const CamerasFile& other) const;
};

CamerasFile ReadCamerasFile(const std::filesystem::path& path);
void WriteCamerasFile(const std::filesystem::path& path, const CamerasFile& file);
nlohmann::json CamerasFileToJson(const CamerasFile& file);

// One of the 68 iBUG landmarks as the views triangulated it (or failed to).
struct Landmark3dEntry {
  int ibug = 0;                        // 1..68
  std::optional<Eigen::Vector3d> xyz;  // world frame, scaled; nullopt: not triangulated
  int num_views = 0;
  std::vector<std::string> views;               // the views the point rests on
  std::vector<std::string> rejected_views;      // views whose landmark disagreed
  std::optional<double> reprojection_error_px;  // RMS over `views`
  std::string failure;                          // why it was not triangulated (written only then)

  bool operator==(const Landmark3dEntry& other) const;
};

struct Landmarks3dFile {
  std::string scheme = "ibug68";
  std::string units = "arbitrary";  // "mm" when the scale is metric
  int num_triangulated = 0;
  // The landmarks' median reprojection error before reconstruct's guidance
  // kept the points that agree with the geometry.
  std::optional<double> median_error_px_as_detected;
  std::vector<Landmark3dEntry> landmarks;  // in file order (index = iBUG - 1)

  // 68 positions, index = iBUG - 1, nullopt where not triangulated.
  std::vector<std::optional<Eigen::Vector3d>> Positions() const;
  bool operator==(const Landmarks3dFile& other) const;
};

Landmarks3dFile ReadLandmarks3dFile(const std::filesystem::path& path);

// A landmark set's triangulation error: the upper median (core/statistics.h)
// over the triangulated landmarks of each one's RMS reprojection error over
// the views its point rests on. Reconstruct gates its landmark tracks on it
// and records it before guidance (median_error_px_as_detected); the fit
// floors each landmark's error at it (of the file as written). One figure
// per landmark, so a landmark seen in many views counts once. nullopt when
// none is triangulated. (Calibrate's trust in its landmark rays is another
// figure, per observation: MedianLandmarkObservationErrorPx.)
std::optional<double> MedianLandmarkTriangulationErrorPx(std::vector<double> rms_errors_px);
std::optional<double> MedianLandmarkTriangulationErrorPx(const Landmarks3dFile& file);
void WriteLandmarks3dFile(const std::filesystem::path& path, const Landmarks3dFile& file);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_RECONSTRUCT_FILES_H_
