// Rigid (similarity) alignment of the base model O to the reconstruction:
// Umeyama's closed form inside a RANSAC + IRLS loop on landmark pairs, then a
// trimmed point-to-plane ICP (Cauchy IRLS weights) on the SfM point cloud. Also the spatial queries
// the non-rigid step shares: nearest neighbours (k-d tree) and closest points on a mesh.
#ifndef HEADFIT_CALIBRATION_RIGID_ALIGNMENT_H_
#define HEADFIT_CALIBRATION_RIGID_ALIGNMENT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/mesh.h"
#include "core/mesh_query.h"
#include "core/options.h"

namespace headfit {

class Config;

// y = scale * rotation * x + translation.
struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Vertices Apply(const Vertices& x) const;
  Similarity Inverse() const;
  Eigen::Matrix4d Matrix() const;
  // {"scale", "rotation": 3 rows, "translation", "matrix": 4 rows}.
  nlohmann::json ToJson() const;
};

// Weighted least-squares similarity dst ~ T(src) (Umeyama 1991). Columns are
// points; `weights` may be empty (uniform). With `fixed_scale` > 0 the scale
// is held at that value. Returns false when the points are degenerate
// (fewer than 3, or collinear).
bool EstimateSimilarity(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                        const Eigen::VectorXd& weights, double fixed_scale, Similarity* result);

struct RobustSimilarityOptions {
  // A pair is an inlier when its residual is below this fraction of the
  // target's extent (RMS distance to the centroid).
  double inlier_fraction_of_extent = 0.08;
  // RANSAC hypotheses from random 3-point samples.
  int ransac_iterations = 300;
  // IRLS refinement rounds with a Cauchy kernel on the inliers.
  int irls_iterations = 10;
  // Seed of the sampler (results are deterministic).
  unsigned seed = 7;

  static const OptionSchema<RobustSimilarityOptions>& Schema();  // section "calibrate"
  void Check() const;
};

struct RobustSimilarityResult {
  Similarity transform;
  std::vector<bool> inliers;
  int num_inliers = 0;
  double rms_inliers = 0.0;  // target units
};

// Throws StageError when fewer than 3 non-collinear pairs agree.
RobustSimilarityResult EstimateSimilarityRobust(const Eigen::Matrix3Xd& src,
                                                const Eigen::Matrix3Xd& dst, double fixed_scale,
                                                const RobustSimilarityOptions& options);

struct IcpOptions {
  // ICP iterations (each re-finds correspondences).
  int iterations = 30;
  // Points further from the aligned surface than this fraction of the model
  // height are ignored (background, hair, shoulders).
  double gate_fraction_of_height = 0.06;
  // Of the gated pairs, keep this fraction with the smallest residuals.
  double trim_fraction = 0.8;
  // Weight of all landmark pairs together relative to all point pairs
  // together; keeps ICP from sliding along the smooth skull.
  double landmark_weight = 0.5;
  // Stop when the transform changes less than this fraction of the height.
  double convergence_fraction = 1e-5;

  static const OptionSchema<IcpOptions>& Schema();  // section "calibrate"
  void Check() const;
};

struct IcpResult {
  Similarity transform;
  int iterations = 0;
  int num_pairs = 0;           // trimmed pairs in the last iteration
  double rms_points = 0.0;     // world units, trimmed pairs
  double rms_landmarks = 0.0;  // world units
  std::vector<double> rms_history;
};

// Refines world_from_model on the point cloud (Gauss-Newton on a similarity
// increment; scale held at `fixed_scale` when > 0). `mesh` is in the model frame;
// landmark pairs (model-frame positions, world targets) anchor the fit.
IcpResult TrimmedIcp(const Mesh& mesh, const Eigen::Matrix3Xd& world_points,
                     const Eigen::Matrix3Xd& model_landmarks,
                     const Eigen::Matrix3Xd& world_landmarks, const Similarity& initial,
                     double fixed_scale, const IcpOptions& options);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_RIGID_ALIGNMENT_H_
