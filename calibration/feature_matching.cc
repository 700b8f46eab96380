#include "calibration/feature_matching.h"

#include <algorithm>
#include <chrono>
#include <mutex>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "calibration/colmap_runner.h"
#include "core/config.h"
#include "core/log.h"
#include "core/parallel.h"

namespace headfit {
namespace {

cv::Mat DescriptorMatrix(const ColmapFeatures& features) {
  cv::Mat bytes(static_cast<int>(features.keypoints.size()), 128, CV_8U,
                const_cast<uint8_t*>(features.descriptors.data()));
  cv::Mat floats;
  bytes.convertTo(floats, CV_32F);
  return floats;
}

// Nearest neighbours by exact L2 distance (OpenCV's brute force: the same
// answer on every run), the ratio test, and, with cross_check, mutual ones.
std::vector<std::pair<uint32_t, uint32_t>> MatchPair(const cv::Mat& a, const cv::Mat& b,
                                                     const FeatureMatchingOptions& options) {
  std::vector<std::pair<uint32_t, uint32_t>> matches;
  if (a.rows < 2 || b.rows < 2) return matches;
  cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
  const auto best = [&](const cv::Mat& query, const cv::Mat& train) {
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(query, train, knn, 2);
    std::vector<int> nearest(query.rows, -1);
    for (const auto& candidates : knn) {
      if (candidates.size() < 2) continue;
      if (candidates[0].distance < options.max_ratio * candidates[1].distance) {
        nearest[candidates[0].queryIdx] = candidates[0].trainIdx;
      }
    }
    return nearest;
  };
  const std::vector<int> a_to_b = best(a, b);
  std::vector<int> b_to_a;
  if (options.cross_check) b_to_a = best(b, a);
  for (int i = 0; i < a.rows; ++i) {
    const int j = a_to_b[i];
    if (j < 0) continue;
    if (options.cross_check && b_to_a[j] != i) continue;
    matches.emplace_back(static_cast<uint32_t>(i), static_cast<uint32_t>(j));
  }
  return matches;
}

}  // namespace

void FeatureMatchingOptions::Check() const {
  CheckOption(max_ratio > 0 && max_ratio <= 1, "matching", "max_ratio must be in (0, 1]");
  CheckOption(max_epipolar_error_px > 0, "matching", "max_epipolar_error_px must be > 0");
  CheckOption(min_inliers >= 8, "matching", "min_inliers must be >= 8");
  CheckOption(ransac_confidence > 0 && ransac_confidence < 1, "matching",
              "ransac_confidence must be in (0, 1)");
}

nlohmann::json MatchColmapDatabase(const std::filesystem::path& database,
                                   const FeatureMatchingOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<ColmapFeatures> features = ReadColmapFeatures(database);
  const int n = static_cast<int>(features.size());
  std::vector<cv::Mat> descriptors(n);
  ParallelFor(n, options.num_threads < 0 ? 0 : options.num_threads,
              [&](int i) { descriptors[i] = DescriptorMatrix(features[i]); });
  std::vector<ColmapPairMatches> pairs;
  std::vector<std::pair<int, int>> index_of_pair;  // feature indices of each pair
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      ColmapPairMatches pair;
      pair.image_id1 = features[i].image_id;
      pair.image_id2 = features[j].image_id;
      pairs.push_back(pair);
      index_of_pair.emplace_back(i, j);
    }
  }
  Progress progress("matching", static_cast<int>(pairs.size()));
  std::mutex progress_mutex;
  ParallelFor(static_cast<int>(pairs.size()), options.num_threads < 0 ? 0 : options.num_threads,
              [&](int p) {
                const auto [i, j] = index_of_pair[p];
                ColmapPairMatches& pair = pairs[p];
                pair.matches = MatchPair(descriptors[i], descriptors[j], options);
                if (static_cast<int>(pair.matches.size()) >= options.min_inliers) {
                  std::vector<cv::Point2f> a, b;
                  for (const auto& [ia, ib] : pair.matches) {
                    a.emplace_back(features[i].keypoints[ia].x(), features[i].keypoints[ia].y());
                    b.emplace_back(features[j].keypoints[ib].x(), features[j].keypoints[ib].y());
                  }
                  // OpenCV's RANSAC draws from a generator with a fixed seed
                  // per call: the same points give the same inliers.
                  cv::Mat mask;
                  const cv::Mat f =
                      cv::findFundamentalMat(a, b, cv::FM_RANSAC, options.max_epipolar_error_px,
                                             options.ransac_confidence, mask);
                  if (f.rows == 3 && f.cols == 3 && !mask.empty()) {
                    std::vector<std::pair<uint32_t, uint32_t>> inliers;
                    for (size_t k = 0; k < pair.matches.size(); ++k) {
                      if (mask.at<uint8_t>(static_cast<int>(k))) inliers.push_back(pair.matches[k]);
                    }
                    if (static_cast<int>(inliers.size()) >= options.min_inliers) {
                      pair.verified = std::move(inliers);
                      for (int r = 0; r < 3; ++r) {
                        for (int c = 0; c < 3; ++c) pair.fundamental(r, c) = f.at<double>(r, c);
                      }
                    }
                  }
                }
                std::lock_guard<std::mutex> lock(progress_mutex);
                progress.Step();
              });
  WriteColmapMatches(database, pairs);
  int verified_pairs = 0;
  long long matches = 0, verified = 0;
  for (const auto& pair : pairs) {
    verified_pairs += pair.verified.empty() ? 0 : 1;
    matches += static_cast<long long>(pair.matches.size());
    verified += static_cast<long long>(pair.verified.size());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {{"pairs", pairs.size()},
          {"verified_pairs", verified_pairs},
          {"matches", matches},
          {"verified_matches", verified},
          {"seconds", seconds}};
}

}  // namespace headfit
