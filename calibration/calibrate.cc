#include "calibration/calibrate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "calibration/image_landmarks.h"
#include "core/config.h"
#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"
#include "core/log.h"
#include "core/statistics.h"

namespace headfit {

namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

bool IsContour(int ibug) { return ibug >= 1 && ibug <= 17; }

std::string Fmt(double value) {
  std::ostringstream out;
  out.precision(4);
  out << value;
  return out.str();
}

// The landmark terms' weight for landmarks of this multi-view noise.
double TrustOfLandmarkNoise(double noise_px, double landmark_noise_px) {
  const double e = noise_px / landmark_noise_px;
  return std::exp(-e * e);
}

}  // namespace

// ---- options ----------------------------------------------------------------

const OptionSchema<CalibrateOptions>& CalibrateOptions::Schema() {
  using O = CalibrateOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("calibrate")
          .Flag("keep_metric_scale", &O::keep_metric_scale,
                "With a metric reconstruction, hold the similarity's scale at 1: the non-rigid "
                "step then absorbs the head's real size.")
          .Number("min_landmarks", &O::min_landmarks, Range::AtLeast(3),
                  "Fewer triangulated landmarks bound on the model than this is an error.")
          .Number("min_points", &O::min_points, Range::AtLeast(0),
                  "With fewer SfM points near the head the point term is dropped and only the "
                  "stiffest level runs: landmarks alone cannot carry a soft deformation.")
          .Number("head_gate_fraction", &O::head_gate_fraction, Range::Above(0),
                  "SfM points further than this fraction of the head height from the rigidly "
                  "aligned O are discarded (background, shoulders).")
          .Number("contour_landmark_weight", &O::contour_landmark_weight, Range::AtLeast(0),
                  "Weight of the jaw-contour landmarks (iBUG 1-17): on a turned head they follow "
                  "the silhouette, not fixed surface points.")
          .Number("max_landmark_error_px", &O::max_landmark_error_px, Range::Above(0),
                  "2D landmarks further than this from the rigidly aligned model's projection "
                  "are detector failures and ignored.")
          .Text("frame", &O::frame, {"procrustes", "data"},
                "C's placement in the model frame: the similarity that best maps O onto the "
                "deformed mesh (C differs from O as little as possible), or the rigid "
                "alignment found from the landmarks and ICP.")
          .Flag("rigid_only", &O::rigid_only,
                "Skip the non-rigid step (C = rigidly aligned O), for debugging.")
          .Nested(&O::landmark_alignment, RobustSimilarityOptions::Schema())
          .Nested(&O::icp, IcpOptions::Schema())
          .Nested(&O::nonrigid, NonrigidOptions::Schema())
          .Number("landmark_noise_px", &O::landmark_noise_px, Range::AtLeast(0),
                  "The landmark terms are weighted by the landmarks' trust exp(-(e / this)^2), "
                  "e = their median multi-view reprojection error: a detector's errors are "
                  "biased alike in every view and would be built into C. 0 = weights as given.")
          .Nested(&O::silhouette, SilhouetteOptions::Schema());
  return schema;
}

void CalibrateOptions::Check() const {
  Schema().CheckValues(*this);
  landmark_alignment.Check();
  icp.Check();
  nonrigid.Check();
  silhouette.Check();
}

CalibrateOptions CalibrateOptions::FromConfig(const Config& config) {
  return ReadOptions<CalibrateOptions>(config);
}

// ---- the calibration ------------------------------------------------------

std::optional<double> MedianLandmarkObservationErrorPx(
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
    const std::vector<CalibrationView>& views, double max_error_px) {
  std::vector<double> errors;
  for (size_t l = 0; l < landmarks3d.size(); ++l) {
    if (!landmarks3d[l]) continue;
    std::vector<double> seen;
    for (const CalibrationView& view : views) {
      if (!view.registered || view.landmarks.size() <= l || !view.landmarks[l]) continue;
      if (view.ToCamera(*landmarks3d[l]).z() <= 0) continue;
      const double e = (view.Project(*landmarks3d[l]) - view.landmarks[l]->head<2>()).norm();
      if (e <= max_error_px) seen.push_back(e);
    }
    if (seen.size() >= 2) errors.insert(errors.end(), seen.begin(), seen.end());
  }
  return UpperMedian(std::move(errors));
}

BoundPoint BoundPointOf(const LandmarkBinding& binding, const Faces& faces) {
  BoundPoint p;
  if (binding.vertex >= 0) {
    p.vertices.setConstant(binding.vertex);
    p.weights = {1, 0, 0};
  } else {
    p.vertices = faces.row(binding.face).transpose();
    p.weights = binding.barycentric;
  }
  return p;
}

namespace {

std::optional<double> LandmarkNoisePx(const CalibrationInput& input,
                                      const CalibrateOptions& options) {
  std::optional<double> noise = MedianLandmarkObservationErrorPx(input.landmarks3d, input.views,
                                                                 options.max_landmark_error_px);
  if (noise && input.detected_landmark_noise_px) {
    noise = std::max(*noise, *input.detected_landmark_noise_px);
  }
  return noise;
}

}  // namespace

double LandmarkTrust(const CalibrationInput& input, const CalibrateOptions& options) {
  if (!(options.landmark_noise_px > 0)) return 1.0;
  const std::optional<double> noise = LandmarkNoisePx(input, options);
  return noise ? TrustOfLandmarkNoise(*noise, options.landmark_noise_px) : 1.0;
}

namespace {

// The calibration's steps, each on values; Calibrate() below chains them.

// A model landmark binding with its triangulated position.
struct LandmarkPair {
  int ibug;
  BoundPoint point;
  Eigen::Vector3d model;
  Eigen::Vector3d world;
};

// binding_of[ibug] (1-based; null when the model does not bind it).
std::vector<const LandmarkBinding*> BindingsByIbug(const LandmarkMap& map) {
  std::vector<const LandmarkBinding*> binding_of(kNumIbugLandmarks + 1, nullptr);
  for (const auto& b : map.bindings) {
    if (b.ibug_index < 1 || b.ibug_index > kNumIbugLandmarks) continue;
    binding_of[b.ibug_index] = &b;
  }
  return binding_of;
}

std::vector<LandmarkPair> PairLandmarks(const CalibrationInput& input,
                                        const std::vector<const LandmarkBinding*>& binding_of) {
  std::vector<LandmarkPair> pairs;
  for (int i = 1; i <= kNumIbugLandmarks; ++i) {
    if (!binding_of[i] || static_cast<int>(input.landmarks3d.size()) < i ||
        !input.landmarks3d[i - 1]) {
      continue;
    }
    LandmarkPair p;
    p.ibug = i;
    p.point = BoundPointOf(*binding_of[i], input.base.faces);
    p.model = p.point.On(input.base.vertices);
    p.world = *input.landmarks3d[i - 1];
    pairs.push_back(p);
  }
  return pairs;
}

// StageError saying whether the model's landmark map or the photos fall short.
void CheckEnoughLandmarkPairs(const CalibrationInput& input, size_t num_pairs,
                              const CalibrateOptions& options) {
  if (static_cast<int>(num_pairs) >= options.min_landmarks) return;
  int num_registered = 0;
  for (const auto& v : input.views) num_registered += v.registered ? 1 : 0;
  int seen_once = 0;
  for (int i = 0; i < kNumIbugLandmarks; ++i) {
    int views = 0;
    for (const auto& v : input.views) {
      if (v.registered && static_cast<int>(v.landmarks.size()) > i && v.landmarks[i]) ++views;
    }
    if (views == 1) ++seen_once;
  }
  int num_triangulated = 0;
  for (const auto& l : input.landmarks3d) num_triangulated += l ? 1 : 0;
  if (static_cast<int>(input.landmark_map.bindings.size()) < options.min_landmarks) {
    // The photos are not the problem: the model lacks the landmark map.
    throw StageError("calibrate: the model binds only " +
                     std::to_string(input.landmark_map.bindings.size()) + " of the 68 landmarks (" +
                     std::to_string(num_triangulated) +
                     " were triangulated from the photos); bind them with `headfit model "
                     "landmarks MODEL -o landmarks.json` and pass --set "
                     "model.landmarks=landmarks.json");
  }
  throw StageError(
      "calibrate: only " + std::to_string(num_pairs) +
      " landmarks are both triangulated (landmarks3d.json) and bound on the model; need >= " +
      std::to_string(options.min_landmarks) + ". " + std::to_string(num_registered) +
      " views are registered and " + std::to_string(seen_once) +
      " landmarks were found in one view only (a 3D landmark needs two views): add photos "
      "that see the face from several angles, or check the landmarks stage's overlays");
}

// Steps 1-2: the landmarks' robust similarity, refined by trimmed ICP on the
// SfM points near the head.
struct RigidAlignment {
  Similarity world_from_model;
  std::vector<LandmarkPair> inlier_pairs;
  Eigen::Matrix3Xd head_points;   // the SfM points near the aligned O
  Eigen::Matrix3Xd inlier_world;  // the inlier landmarks' positions
  Json landmarks_diagnostics;
  Json icp_diagnostics;
};

// The SfM points within `fraction` of the head height of O placed by `t`.
Eigen::Matrix3Xd PointsNearHead(const CalibrationInput& input, const Similarity& t, double fraction,
                                double height) {
  std::vector<int> keep;
  if (input.points.cols() > 0) {
    const SurfaceQuery query(t.Apply(input.base.vertices), input.base.faces);
    const double gate = fraction * height * t.scale;
    for (int j = 0; j < input.points.cols(); ++j) {
      if (query.Closest(input.points.col(j)).distance < gate) keep.push_back(j);
    }
  }
  Eigen::Matrix3Xd p(3, keep.size());
  for (size_t k = 0; k < keep.size(); ++k) p.col(k) = input.points.col(keep[k]);
  return p;
}

RigidAlignment AlignRigidly(const CalibrationInput& input, const std::vector<LandmarkPair>& pairs,
                            double fixed_scale, double height, const CalibrateOptions& options) {
  const Mesh& base = input.base;
  Eigen::Matrix3Xd src(3, pairs.size()), dst(3, pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    src.col(k) = pairs[k].model;
    dst.col(k) = pairs[k].world;
  }
  const auto t_rigid = Clock::now();
  const RobustSimilarityResult robust =
      EstimateSimilarityRobust(src, dst, fixed_scale, options.landmark_alignment);
  if (robust.num_inliers < options.min_landmarks) {
    throw StageError("calibrate: only " + std::to_string(robust.num_inliers) + " of " +
                     std::to_string(pairs.size()) +
                     " triangulated landmarks agree with the model's landmark layout; the "
                     "landmarks or the reconstruction are unreliable");
  }
  RigidAlignment rigid;
  Json rejected_landmarks = Json::array();
  for (size_t k = 0; k < pairs.size(); ++k) {
    if (robust.inliers[k]) {
      rigid.inlier_pairs.push_back(pairs[k]);
    } else {
      rejected_landmarks.push_back(pairs[k].ibug);
    }
  }
  rigid.landmarks_diagnostics = {
      {"pairs", pairs.size()},
      {"inliers", robust.num_inliers},
      {"rejected_ibug", rejected_landmarks},
      {"rms", robust.rms_inliers},
      {"rms_rel_height", robust.rms_inliers / (height * robust.transform.scale)},
      {"scale_fixed", fixed_scale > 0}};

  rigid.head_points = PointsNearHead(input, robust.transform, options.head_gate_fraction, height);
  Eigen::Matrix3Xd lm_model(3, rigid.inlier_pairs.size());
  rigid.inlier_world.resize(3, rigid.inlier_pairs.size());
  for (size_t k = 0; k < rigid.inlier_pairs.size(); ++k) {
    lm_model.col(k) = rigid.inlier_pairs[k].model;
    rigid.inlier_world.col(k) = rigid.inlier_pairs[k].world;
  }
  rigid.world_from_model = robust.transform;
  Json& diag_icp = rigid.icp_diagnostics;
  diag_icp = {{"points_total", input.points.cols()},
              {"points_near_head", rigid.head_points.cols()}};
  if (rigid.head_points.cols() >= 3) {
    const IcpResult icp = TrimmedIcp(base, rigid.head_points, lm_model, rigid.inlier_world,
                                     robust.transform, fixed_scale, options.icp);
    rigid.world_from_model = icp.transform;
    diag_icp["iterations"] = icp.iterations;
    diag_icp["pairs"] = icp.num_pairs;
    diag_icp["rms_points"] = icp.rms_points;
    diag_icp["rms_landmarks"] = icp.rms_landmarks;
    diag_icp["rms_history"] = icp.rms_history;
    // Re-gate with the refined pose.
    rigid.head_points =
        PointsNearHead(input, rigid.world_from_model, options.head_gate_fraction, height);
  }
  diag_icp["points_used"] = rigid.head_points.cols();
  diag_icp["seconds"] = SecondsSince(t_rigid);
  return rigid;
}

// Step 3: the non-rigid step's point, 3D landmark and 2D landmark-ray data
// (world frame); 2D landmarks far from the rigidly aligned O are dropped.
struct LandmarkData {
  NonrigidData data;
  int dropped_2d = 0;
  std::vector<int> views_per_landmark;  // by iBUG index
};

LandmarkData CollectNonrigidData(const CalibrationInput& input, const RigidAlignment& rigid,
                                 const Vertices& rigid_world, bool few_points,
                                 const std::vector<const LandmarkBinding*>& binding_of,
                                 const CalibrateOptions& options) {
  LandmarkData out;
  NonrigidData& data = out.data;
  if (!few_points) data.points = rigid.head_points;
  for (const auto& p : rigid.inlier_pairs) {
    LandmarkTarget t;
    t.landmark = p.ibug;
    t.point = p.point;
    t.target = p.world;
    t.weight = IsContour(p.ibug) ? options.contour_landmark_weight : 1.0;
    data.landmarks.push_back(t);
  }
  out.views_per_landmark.assign(kNumIbugLandmarks + 1, 0);
  for (size_t v = 0; v < input.views.size(); ++v) {
    const CalibrationView& view = input.views[v];
    if (!view.registered) continue;
    for (int i = 1; i <= kNumIbugLandmarks; ++i) {
      if (!binding_of[i] || static_cast<int>(view.landmarks.size()) < i || !view.landmarks[i - 1]) {
        continue;
      }
      const Eigen::Vector3d& obs = *view.landmarks[i - 1];
      const BoundPoint bp = BoundPointOf(*binding_of[i], input.base.faces);
      const Eigen::Vector3d x = bp.On(rigid_world);
      if (view.ToCamera(x).z() <= 0) continue;
      if ((view.Project(x) - obs.head<2>()).norm() > options.max_landmark_error_px) {
        ++out.dropped_2d;
        continue;
      }
      RayTarget r;
      r.landmark = i;
      r.view = static_cast<int>(v);
      r.point = bp;
      r.origin = view.Center();
      r.direction = view.RayDirection(obs.head<2>());
      const double confidence = obs.z() > 0 ? std::min(obs.z(), 1.0) : 1.0;
      r.weight = confidence * (IsContour(i) ? options.contour_landmark_weight : 1.0);
      data.rays.push_back(r);
      ++out.views_per_landmark[i];
    }
  }
  return out;
}

// The vertices whose rim the silhouette term matches with region "face":
// between the chin and the brows along the model's chin-to-brow axis. Empty
// (the whole outline) for region "head", or with a warning when the map
// lacks the chin or the brows.
std::vector<bool> SilhouetteVertices(const CalibrationInput& input,
                                     const std::vector<const LandmarkBinding*>& binding_of,
                                     const CalibrateOptions& options,
                                     std::vector<std::string>* warnings) {
  std::vector<bool> use_vertex;
  if (options.silhouette.region != "face") return use_vertex;
  const Mesh& base = input.base;
  const auto position = [&](int ibug) -> std::optional<Eigen::Vector3d> {
    if (!binding_of[ibug]) return std::nullopt;
    return BoundPointOf(*binding_of[ibug], base.faces).On(base.vertices);
  };
  Eigen::Vector3d brows = Eigen::Vector3d::Zero();
  int num_brows = 0;
  for (int i = 18; i <= 27; ++i) {
    if (const auto p = position(i)) {
      brows += *p;
      ++num_brows;
    }
  }
  const auto chin = position(9);
  if (chin && num_brows > 0) {
    brows /= num_brows;
    const Eigen::Vector3d up = (brows - *chin).normalized();
    const double low = up.dot(*chin), high = up.dot(brows);
    use_vertex.resize(base.num_vertices());
    for (int i = 0; i < base.num_vertices(); ++i) {
      const double h = up.dot(base.vertices.row(i).transpose());
      use_vertex[i] = h >= low && h <= high;
    }
  } else {
    warnings->push_back(
        "calibrate.silhouette_region 'face' needs the chin (iBUG 9) and brow (18-27) "
        "landmarks in the model's landmark map; using the whole outline");
  }
  return use_vertex;
}

// Step 4: the non-rigid registration of the rigidly aligned O onto `data`,
// with the landmark terms scaled by the landmarks' trust.
struct NonrigidStep {
  Vertices calibrated_world;
  std::vector<std::string> warnings;
  Json diagnostics = Json::object();
};

NonrigidStep RegisterNonrigidly(const CalibrationInput& input, const Vertices& rigid_world,
                                const NonrigidData& data, bool few_points,
                                const SilhouetteMatcher* silhouettes, int silhouette_views,
                                const CalibrateOptions& options) {
  const auto t_nonrigid = Clock::now();
  NonrigidStep step;
  step.calibrated_world = rigid_world;
  Json& diag_nonrigid = step.diagnostics;
  if (options.rigid_only) {
    diag_nonrigid["skipped"] = "calibrate.rigid_only";
    diag_nonrigid["seconds"] = SecondsSince(t_nonrigid);
    return step;
  }
  NonrigidOptions nonrigid = options.nonrigid;
  if (options.landmark_noise_px > 0) {
    const std::optional<double> noise = LandmarkNoisePx(input, options);
    if (noise) {
      const double trust = TrustOfLandmarkNoise(*noise, options.landmark_noise_px);
      nonrigid.ray_weight *= trust;
      nonrigid.landmark_weight *= trust;
      diag_nonrigid["landmark_reprojection_median_px"] = *noise;
      diag_nonrigid["landmark_trust"] = trust;
      LogVerbose("calibrate: landmarks reproject to a median of " + Fmt(*noise) +
                 " px across views: trust " + Fmt(trust) + ", ray weight " +
                 Fmt(nonrigid.ray_weight) + ", 3D landmark weight " +
                 Fmt(nonrigid.landmark_weight));
    }
  }
  diag_nonrigid["ray_weight"] = nonrigid.ray_weight;
  diag_nonrigid["landmark_weight"] = nonrigid.landmark_weight;
  if (few_points) {
    nonrigid.stiffness_schedule.resize(1);
    nonrigid.displacement_stiffness_schedule.resize(1);
  }
  Mesh rigid_mesh{rigid_world, input.base.faces};
  const NonrigidResult nr = DeformNonrigid(rigid_mesh, data, nonrigid);
  step.warnings = nr.warnings;
  step.calibrated_world = nr.vertices;
  Json levels = Json::array();
  for (const auto& l : nr.levels) {
    levels.push_back({{"stiffness", l.stiffness},
                      {"points", l.num_points},
                      {"rms_points", l.rms_points},
                      {"rms_landmarks", l.rms_landmarks},
                      {"rms_rays", l.rms_rays},
                      {"silhouette_rays", l.num_silhouette},
                      {"rms_silhouette", l.rms_silhouette},
                      {"flipped_fraction", l.flipped_fraction},
                      {"accepted", l.accepted},
                      {"seconds", l.seconds}});
  }
  diag_nonrigid["levels"] = levels;
  diag_nonrigid["deformation"] = nonrigid.deformation;
  diag_nonrigid["rounds"] = nr.rounds;
  diag_nonrigid["factorizations"] = nr.factorizations;
  diag_nonrigid["rays"] = data.rays.size();
  if (data.silhouette_rays) {
    // How far the outline of the rigid O and of C lie from the masks'.
    Json silhouette = {{"views", silhouette_views}};
    for (const auto& [key, mesh_vertices] :
         {std::pair<const char*, const Vertices*>{"rigid", &rigid_world},
          {"calibrated", &step.calibrated_world}}) {
      SilhouetteMatchStats stats;
      silhouettes->Rays(*mesh_vertices, &stats);
      silhouette[key] = {{"rim_points", stats.rim_points},
                         {"matched", stats.matched},
                         {"rms_px", stats.rms_px},
                         {"outline_samples", stats.outline_samples},
                         {"outline_matched", stats.outline_matched},
                         {"outline_rms_px", stats.outline_rms_px}};
    }
    diag_nonrigid["silhouette"] = silhouette;
  }
  diag_nonrigid["landmarks"] = data.landmarks.size();
  diag_nonrigid["points"] = data.points.cols();
  diag_nonrigid["seconds"] = SecondsSince(t_nonrigid);
  return step;
}

// Per vertex of C (world frame), the distance to the nearest used datum
// (point or landmark), in model units.
Eigen::VectorXd DistanceToData(const Vertices& calibrated_world, const RigidAlignment& rigid,
                               double world_per_model_unit) {
  Eigen::Matrix3Xd data_points(3, rigid.head_points.cols() + rigid.inlier_pairs.size());
  data_points << rigid.head_points, rigid.inlier_world;
  Eigen::VectorXd distance = Eigen::VectorXd::Zero(calibrated_world.rows());
  const PointIndex index(data_points);
  std::vector<int> idx;
  std::vector<double> d2;
  for (Eigen::Index i = 0; i < calibrated_world.rows(); ++i) {
    index.Nearest(calibrated_world.row(i).transpose(), 1, &idx, &d2);
    distance[i] = std::sqrt(d2[0]) / world_per_model_unit;
  }
  return distance;
}

// Point-to-surface RMS of the used points (the closest 90 %), model units.
double SurfaceRms(const Vertices& world_vertices, const Faces& faces,
                  const Eigen::Matrix3Xd& head_points, double world_per_model_unit) {
  if (head_points.cols() == 0) return 0.0;
  const SurfaceQuery query(world_vertices, faces);
  std::vector<double> d;
  for (int j = 0; j < head_points.cols(); ++j)
    d.push_back(query.Closest(head_points.col(j)).distance);
  std::sort(d.begin(), d.end());
  d.resize(std::max<size_t>(1, static_cast<size_t>(0.9 * d.size())));
  double s = 0;
  for (double x : d) s += x * x;
  return std::sqrt(s / d.size()) / world_per_model_unit;
}

// C's and the rigid O's landmark reprojection per registered view.
std::vector<ViewReprojection> ViewReprojections(
    const CalibrationInput& input, const Vertices& calibrated_world, const Vertices& rigid_world,
    const std::vector<const LandmarkBinding*>& binding_of) {
  std::vector<ViewReprojection> reprojections;
  for (const auto& view : input.views) {
    if (!view.registered) continue;
    ViewReprojection rep;
    rep.name = view.name;
    double sum = 0, sum_rigid = 0;
    for (int i = 1; i <= kNumIbugLandmarks; ++i) {
      if (!binding_of[i] || static_cast<int>(view.landmarks.size()) < i || !view.landmarks[i - 1]) {
        continue;
      }
      const BoundPoint bp = BoundPointOf(*binding_of[i], input.base.faces);
      const Eigen::Vector3d x = bp.On(calibrated_world), x0 = bp.On(rigid_world);
      if (view.ToCamera(x).z() <= 0) continue;
      const Eigen::Vector2d obs = view.landmarks[i - 1]->head<2>();
      const double e = (view.Project(x) - obs).norm();
      const double e0 = (view.Project(x0) - obs).norm();
      sum += e * e;
      sum_rigid += e0 * e0;
      rep.max_px = std::max(rep.max_px, e);
      ++rep.num_landmarks;
    }
    if (rep.num_landmarks > 0) {
      rep.rms_px = std::sqrt(sum / rep.num_landmarks);
      rep.rigid_rms_px = std::sqrt(sum_rigid / rep.num_landmarks);
    }
    reprojections.push_back(rep);
  }
  return reprojections;
}

}  // namespace

CalibrationResult Calibrate(const CalibrationInput& input, const CalibrateOptions& options) {
  options.Check();
  const auto start = Clock::now();
  CalibrationResult result;
  const Mesh& base = input.base;
  if (base.num_vertices() == 0 || base.num_faces() == 0) {
    throw StageError("calibrate: the base model O has no vertices or faces");
  }
  const double height =
      input.model_height > 0 ? input.model_height : BoundingBoxSize(base.vertices).maxCoeff();
  auto warn = [&](const std::string& message) {
    result.warnings.push_back(message);
    LogWarning("calibrate: " + message);
  };

  const std::vector<const LandmarkBinding*> binding_of = BindingsByIbug(input.landmark_map);
  const std::vector<LandmarkPair> pairs = PairLandmarks(input, binding_of);
  CheckEnoughLandmarkPairs(input, pairs.size(), options);

  // 1-2. Rigid: the landmarks' similarity, then ICP on the points.
  const double fixed_scale =
      (input.metric && options.keep_metric_scale) ? input.model_meters_per_unit / 0.001 : 0.0;
  const RigidAlignment rigid = AlignRigidly(input, pairs, fixed_scale, height, options);
  const Eigen::Matrix3Xd& head_points = rigid.head_points;
  const bool few_points = head_points.cols() < options.min_points;
  if (few_points) {
    warn("only " + std::to_string(head_points.cols()) + " SfM points lie near the head (of " +
         std::to_string(input.points.cols()) + "; need " + std::to_string(options.min_points) +
         " for a free-form fit): the non-rigid step uses the landmarks only, at the stiffest "
         "level, so C stays close to the rigidly aligned O");
  }
  const Vertices rigid_world = rigid.world_from_model.Apply(base.vertices);

  // 3. Non-rigid data in the world frame.
  LandmarkData landmark_data =
      CollectNonrigidData(input, rigid, rigid_world, few_points, binding_of, options);
  NonrigidData& data = landmark_data.data;
  int silhouette_views = 0;
  for (const auto& view : input.views) silhouette_views += view.registered && view.HasSilhouette();
  std::optional<SilhouetteMatcher> silhouettes;
  if (silhouette_views > 0 && options.nonrigid.silhouette_weight > 0 && !few_points) {
    std::vector<std::string> region_warnings;
    std::vector<bool> use_vertex = SilhouetteVertices(input, binding_of, options, &region_warnings);
    for (const std::string& w : region_warnings) warn(w);
    silhouettes.emplace(base.faces, input.views, options.silhouette, std::move(use_vertex));
    data.silhouette_rays = [&](const Vertices& current) { return silhouettes->Rays(current); };
  }
  if (landmark_data.dropped_2d > 0) {
    warn(std::to_string(landmark_data.dropped_2d) + " 2D landmarks lie more than " +
         Fmt(options.max_landmark_error_px) +
         " px from the aligned model and were ignored (detector failures?)");
  }

  // 4. Non-rigid registration.
  NonrigidStep nonrigid =
      RegisterNonrigidly(input, rigid_world, data, few_points,
                         silhouettes ? &*silhouettes : nullptr, silhouette_views, options);
  for (auto& w : nonrigid.warnings) result.warnings.push_back(std::move(w));
  const Vertices& calibrated_world = nonrigid.calibrated_world;
  Json& diag_nonrigid = nonrigid.diagnostics;

  // 5. Back to the model frame; diagnostics.
  Similarity world_from_model = rigid.world_from_model;
  result.data_world_from_model = world_from_model;
  if (options.frame == "procrustes" && !options.rigid_only) {
    Similarity procrustes;
    if (EstimateSimilarity(base.vertices.transpose(), calibrated_world.transpose(), {}, fixed_scale,
                           &procrustes)) {
      world_from_model = procrustes;
    }
  }
  const Similarity model_from_world = world_from_model.Inverse();
  result.world_from_model = world_from_model;
  result.calibrated.vertices = model_from_world.Apply(calibrated_world);
  result.calibrated.faces = base.faces;
  const Eigen::VectorXd displacement =
      (result.calibrated.vertices - base.vertices).rowwise().norm();
  diag_nonrigid["displacement_mean_rel_height"] = displacement.mean() / height;
  diag_nonrigid["displacement_max_rel_height"] = displacement.maxCoeff() / height;

  result.distance_to_data = DistanceToData(calibrated_world, rigid, world_from_model.scale);
  const double rigid_rms = SurfaceRms(rigid_world, base.faces, head_points, world_from_model.scale);
  const double final_rms =
      SurfaceRms(calibrated_world, base.faces, head_points, world_from_model.scale);
  result.reprojection = ViewReprojections(input, calibrated_world, rigid_world, binding_of);
  Json diag_views = Json::array();
  for (const ViewReprojection& rep : result.reprojection) {
    diag_views.push_back({{"name", rep.name},
                          {"landmarks", rep.num_landmarks},
                          {"rms_px", rep.rms_px},
                          {"max_px", rep.max_px},
                          {"rigid_rms_px", rep.rigid_rms_px}});
  }
  int multi_view = 0;
  for (int i = 1; i <= kNumIbugLandmarks; ++i) {
    multi_view += landmark_data.views_per_landmark[i] >= 2 ? 1 : 0;
  }
  if (multi_view == 0 && !data.rays.empty()) {
    warn(
        "every 2D landmark was seen in one view only; depth comes from the 3D landmarks and "
        "the point cloud alone");
  }

  result.diagnostics = {{"model_height", height},
                        {"metric", input.metric},
                        {"frame", options.frame},
                        {"data_world_from_model", result.data_world_from_model.ToJson()},
                        {"landmark_alignment", rigid.landmarks_diagnostics},
                        {"icp", rigid.icp_diagnostics},
                        {"nonrigid", diag_nonrigid},
                        {"surface_rms_rigid", rigid_rms},
                        {"surface_rms_calibrated", final_rms},
                        {"surface_rms_rigid_rel_height", rigid_rms / height},
                        {"surface_rms_calibrated_rel_height", final_rms / height},
                        {"views", diag_views},
                        {"seconds", SecondsSince(start)}};
  LogInfo("calibrate: scale " + Fmt(world_from_model.scale) + ", " +
          std::to_string(head_points.cols()) + " points, point-to-surface rms " +
          Fmt(100 * rigid_rms / height) + "% -> " + Fmt(100 * final_rms / height) +
          "% of head height");
  return result;
}

// ---- readers ----------------------------------------------------------------

namespace {

struct PlyProperty {
  std::string name;
  std::string type;        // scalar type, or the item type of a list
  std::string count_type;  // non-empty for lists
};
struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

int PlyTypeSize(const std::string& type, const std::string& source) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
  if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
  if (type == "int" || type == "uint" || type == "int32" || type == "uint32" || type == "float" ||
      type == "float32") {
    return 4;
  }
  if (type == "double" || type == "float64") return 8;
  throw InputError(source + ": unknown PLY property type '" + type + "'");
}

double ReadBinary(const char* data, const std::string& type, bool swap) {
  char buffer[8];
  const int size = (type == "double" || type == "float64") ? 8
                   : (type == "float" || type == "float32" || type == "int" || type == "uint" ||
                      type == "int32" || type == "uint32")
                       ? 4
                   : (type == "short" || type == "ushort" || type == "int16" || type == "uint16")
                       ? 2
                       : 1;
  std::memcpy(buffer, data, size);
  if (swap) std::reverse(buffer, buffer + size);
  auto as = [&](auto value) {
    std::memcpy(&value, buffer, sizeof(value));
    return static_cast<double>(value);
  };
  if (type == "char" || type == "int8") return as(int8_t{});
  if (type == "uchar" || type == "uint8") return as(uint8_t{});
  if (type == "short" || type == "int16") return as(int16_t{});
  if (type == "ushort" || type == "uint16") return as(uint16_t{});
  if (type == "int" || type == "int32") return as(int32_t{});
  if (type == "uint" || type == "uint32") return as(uint32_t{});
  if (type == "float" || type == "float32") return as(float{});
  return as(double{});
}

}  // namespace

Eigen::Matrix3Xd ReadPlyPoints(const std::filesystem::path& path) {
  const std::string source = path.string();
  const std::string content = ReadFileToString(path);
  const size_t header_end = content.find("end_header");
  if (content.rfind("ply", 0) != 0 || header_end == std::string::npos) {
    throw InputError(source + ": not a PLY file (no 'ply' magic or 'end_header')");
  }
  size_t body = content.find('\n', header_end);
  if (body == std::string::npos) throw InputError(source + ": PLY header not terminated");
  ++body;
  std::istringstream header(content.substr(0, header_end));
  std::string format;
  std::vector<PlyElement> elements;
  std::string line;
  int line_number = 0;
  while (std::getline(header, line)) {
    ++line_number;
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (word == "format") {
      in >> format;
    } else if (word == "element") {
      PlyElement e;
      in >> e.name >> e.count;
      if (!in || e.count < 0) {
        throw InputError(source + ":" + std::to_string(line_number) + ": bad element line");
      }
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) {
        throw InputError(source + ":" + std::to_string(line_number) +
                         ": property before any element");
      }
      PlyProperty p;
      std::string type;
      in >> type;
      if (type == "list") {
        in >> p.count_type >> p.type >> p.name;
      } else {
        p.type = type;
        in >> p.name;
      }
      elements.back().properties.push_back(p);
    }
  }
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian") {
    throw InputError(source + ": unsupported PLY format '" + format + "'");
  }
  const bool ascii = format == "ascii";
  const uint16_t probe = 1;
  const bool little_host = *reinterpret_cast<const uint8_t*>(&probe) == 1;
  const bool swap = !ascii && ((format == "binary_little_endian") != little_host);

  std::istringstream text(ascii ? content.substr(body) : std::string());
  size_t offset = body;
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex";
    int ix = -1, iy = -1, iz = -1;
    for (size_t k = 0; k < e.properties.size(); ++k) {
      if (e.properties[k].name == "x") ix = static_cast<int>(k);
      if (e.properties[k].name == "y") iy = static_cast<int>(k);
      if (e.properties[k].name == "z") iz = static_cast<int>(k);
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) {
      throw InputError(source + ": the vertex element has no x, y, z properties");
    }
    Eigen::Matrix3Xd points(3, is_vertex ? e.count : 0);
    for (int64_t r = 0; r < e.count; ++r) {
      double xyz[3] = {0, 0, 0};
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        int items = 1;
        double value = 0;
        if (ascii) {
          if (!p.count_type.empty()) {
            if (!(text >> value)) throw InputError(source + ": PLY data ends early");
            items = static_cast<int>(value);
          }
          for (int i = 0; i < items; ++i) {
            if (!(text >> value)) throw InputError(source + ": PLY data ends early");
          }
        } else {
          if (!p.count_type.empty()) {
            const int size = PlyTypeSize(p.count_type, source);
            if (offset + size > content.size()) throw InputError(source + ": PLY data ends early");
            items = static_cast<int>(ReadBinary(content.data() + offset, p.count_type, swap));
            offset += size;
          }
          const int size = PlyTypeSize(p.type, source);
          if (offset + static_cast<size_t>(size) * items > content.size()) {
            throw InputError(source + ": PLY data ends early");
          }
          if (items == 1) value = ReadBinary(content.data() + offset, p.type, swap);
          offset += static_cast<size_t>(size) * items;
        }
        if (is_vertex && static_cast<int>(k) == ix) xyz[0] = value;
        if (is_vertex && static_cast<int>(k) == iy) xyz[1] = value;
        if (is_vertex && static_cast<int>(k) == iz) xyz[2] = value;
      }
      if (is_vertex) {
        if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2])) {
          throw InputError(source + ": vertex " + std::to_string(r) + " is not finite");
        }
        points.col(r) = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
      }
    }
    if (is_vertex) return points;
  }
  throw InputError(source + ": the PLY file has no vertex element");
}

std::vector<CalibrationView> ReadViews(const std::filesystem::path& cameras_json,
                                       const std::filesystem::path& landmarks_json, bool* metric) {
  const CamerasFile cameras = ReadCamerasFile(cameras_json);
  if (metric) *metric = cameras.Metric();
  std::map<std::string, ImageLandmarks> landmarks;
  if (!landmarks_json.empty()) landmarks = ReadLandmarksFile(landmarks_json);
  std::vector<CalibrationView> views;
  for (const auto& [name, entry] : cameras.images) {
    CalibrationView v;
    v.name = name;
    v.registered = entry.registered;
    if (v.registered) {
      v.fx = entry.fx;
      v.fy = entry.fy;
      v.cx = entry.cx;
      v.cy = entry.cy;
      v.width = entry.width;
      v.height = entry.height;
      v.k1 = entry.k1;
      v.k2 = entry.k2;
      v.p1 = entry.p1;
      v.p2 = entry.p2;
      v.camera_from_world = entry.camera_from_world;
    }
    v.landmarks.assign(kNumIbugLandmarks, std::nullopt);
    const auto found = landmarks.find(name);
    if (found != landmarks.end()) {
      const auto& points = found->second.points;
      for (size_t i = 0; i < points.size() && i < kNumIbugLandmarks; ++i) {
        if (!points[i]) continue;
        v.landmarks[i] =
            Eigen::Vector3d(points[i]->xy.x(), points[i]->xy.y(), points[i]->confidence);
      }
    }
    views.push_back(v);
  }
  return views;
}

std::vector<std::optional<Eigen::Vector3d>> ReadLandmarks3d(const std::filesystem::path& path) {
  return ReadLandmarks3dFile(path).Positions();
}

}  // namespace headfit
