// Running the COLMAP command line (Debian colmap 3.8, CPU only) and the few
// reads/writes of its SQLite database that known intrinsics and known-rig
// mode need.
#ifndef HEADFIT_CALIBRATION_COLMAP_RUNNER_H_
#define HEADFIT_CALIBRATION_COLMAP_RUNNER_H_

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calibration/colmap_model.h"

namespace headfit {

using ColmapArgs = std::vector<std::pair<std::string, std::string>>;  // --key value

// The COLMAP executable: a path, or a name looked up on PATH. Throws
// StageError explaining how to install it when it cannot be found.
std::filesystem::path FindColmapExecutable(const std::string& name_or_path);

// Runs `colmap <command> --key value ...` with QT_QPA_PLATFORM=offscreen.
// Every output line goes to the stage log (verbose on the console); lines
// matching `progress_regex` (if not empty) advance a Progress of
// `progress_total` steps labelled `label`. Throws StageError naming the
// command, the exit status or signal and the last output lines.
void RunColmap(const std::filesystem::path& executable, const std::string& command,
               const ColmapArgs& args, const std::string& label,
               const std::string& progress_regex = "", int progress_total = 0);

// The images table of a COLMAP database.
struct ColmapDatabaseImage {
  int image_id = 0;
  int camera_id = 0;
  std::string name;
};
std::vector<ColmapDatabaseImage> ReadColmapDatabaseImages(const std::filesystem::path& database);

// Overwrites a camera of the database (COLMAP model name, parameters in
// COLMAP's pixel convention) and marks its focal length as known.
void WriteColmapDatabaseCamera(const std::filesystem::path& database, const ColmapCamera& camera);

// Reassigns the database's images to cameras, keeping features and matches:
// shared, one camera for every image (the first image's); otherwise one
// camera per image (copies of the camera each used, with its parameters and
// prior). A shared camera needs every image to have the same size: when they
// differ nothing changes and it returns false. One transaction.
bool SetColmapCameraSharing(const std::filesystem::path& database, bool shared);

// The SIFT features of one database image: keypoint positions (COLMAP's
// pixel convention, one row each) and their 128-byte descriptors.
struct ColmapFeatures {
  int image_id = 0;
  std::vector<Eigen::Vector2f> keypoints;
  std::vector<uint8_t> descriptors;  // 128 per keypoint, row-major
};
// Every image's features, by ascending image id.
std::vector<ColmapFeatures> ReadColmapFeatures(const std::filesystem::path& database);

// The matches of one image pair (image_id1 < image_id2): raw matches, and
// the verified inliers with their fundamental matrix (none when verified
// is empty). Indices are keypoint rows.
struct ColmapPairMatches {
  int image_id1 = 0;
  int image_id2 = 0;
  std::vector<std::pair<uint32_t, uint32_t>> matches;
  std::vector<std::pair<uint32_t, uint32_t>> verified;
  Eigen::Matrix3d fundamental = Eigen::Matrix3d::Zero();
};
// Replaces the database's matches and two_view_geometries with `pairs`
// (pairs with verified matches as UNCALIBRATED geometries, the others with
// raw matches only). One transaction.
void WriteColmapMatches(const std::filesystem::path& database,
                        const std::vector<ColmapPairMatches>& pairs);

// Appends the cameras, images, keypoints and descriptors of each database
// of `sources` (in order; each one's images in id order) to `target`, under
// new ids: feature extraction split over processes, merged so that image
// ids follow the split's order. One transaction per source.
void MergeColmapDatabases(const std::filesystem::path& target,
                          const std::vector<std::filesystem::path>& sources);

// Number of keypoints per image name, for diagnostics.
std::vector<std::pair<std::string, int>> ReadColmapKeypointCounts(
    const std::filesystem::path& database);

// COLMAP's id of the image pair (id1, id2), id1 < id2 (src/base/database.h).
inline int64_t ColmapPairId(int image_id1, int image_id2) {
  constexpr int64_t kMaxNumImages = 2147483647;
  return static_cast<int64_t>(image_id1) * kMaxNumImages + image_id2;
}

// Adds tracks the mapper should use beside its feature matches:
// `points_by_image` maps a database image id to its points (pixel positions
// in COLMAP's convention, the top-left corner at 0), where entry t of every
// image is the same scene point (nullopt: not seen there). They are appended
// to the images' keypoints, and every pair of images that sees t gets the
// match as a verified inlier (two_view_geometries; pairs without verified
// matches become calibrated ones). One transaction. Returns each image's
// keypoint count before, which is the index of its first added point.
std::map<int, int> AppendColmapTracks(
    const std::filesystem::path& database,
    const std::map<int, std::vector<std::optional<Eigen::Vector2d>>>& points_by_image);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_COLMAP_RUNNER_H_
