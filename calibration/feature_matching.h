// Exhaustive SIFT matching and two-view verification of a COLMAP database,
// repeatable: the same database gives bit-identical matches and verified
// geometries whatever the thread count, because each pair is matched by
// exact nearest neighbours and verified by OpenCV's RANSAC with its fixed
// seed, independently of the others. COLMAP 3.8's own exhaustive_matcher
// is not repeatable (its raw matches differ run to run even with one
// thread: docs/results/2026-12-21-real-photos.md), and its mapper is, so
// this is where headfit pins a reconstruction (reconstruct.matcher).
#ifndef HEADFIT_CALIBRATION_FEATURE_MATCHING_H_
#define HEADFIT_CALIBRATION_FEATURE_MATCHING_H_

#include <filesystem>
#include <nlohmann/json.hpp>

namespace headfit {

struct FeatureMatchingOptions {
  // Lowe's ratio test between the best and second-best descriptor distance
  // (COLMAP's SiftMatching.max_ratio).
  double max_ratio = 0.8;
  // Keep a match only when each feature is the other's nearest neighbour
  // (COLMAP's SiftMatching.cross_check).
  bool cross_check = true;
  // RANSAC threshold on the distance to the epipolar line, in pixels
  // (COLMAP's SiftMatching.max_error).
  double max_epipolar_error_px = 4.0;
  // A pair with fewer verified matches gets none (COLMAP's
  // SiftMatching.min_num_inliers).
  int min_inliers = 15;
  double ransac_confidence = 0.999;
  // Worker threads over pairs (-1: all cores); results do not depend on it.
  int num_threads = -1;
  void Check() const;
};

// Reads the database's keypoints and descriptors, matches every pair of
// images, and writes the raw matches (`matches`) and the verified ones with
// their fundamental matrix (`two_view_geometries`, config UNCALIBRATED, as
// COLMAP's mapper reads them), replacing any there. One transaction.
// Returns a summary (pairs, verified pairs, matches, seconds). Throws
// StageError for a database it cannot read or write.
nlohmann::json MatchColmapDatabase(const std::filesystem::path& database,
                                   const FeatureMatchingOptions& options);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_FEATURE_MATCHING_H_
