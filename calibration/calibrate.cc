#include "calibration/calibrate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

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
  CalibrateOptions o;
  Schema().Read(config, &o);
  o.Check();
  return o;
}

// ---- the calibration ------------------------------------------------------

std::optional<double> MedianLandmarkReprojectionPx(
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
  std::optional<double> noise =
      MedianLandmarkReprojectionPx(input.landmarks3d, input.views, options.max_landmark_error_px);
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

  // Landmark pairs: model binding + triangulated position.
  struct Pair {
    int ibug;
    BoundPoint point;
    Eigen::Vector3d model;
    Eigen::Vector3d world;
  };
  std::vector<Pair> pairs;
  std::vector<const LandmarkBinding*> binding_of(kNumIbugLandmarks + 1, nullptr);
  for (const auto& b : input.landmark_map.bindings) {
    if (b.ibug_index < 1 || b.ibug_index > kNumIbugLandmarks) continue;
    binding_of[b.ibug_index] = &b;
  }
  auto bound_point = [&](const LandmarkBinding& b) { return BoundPointOf(b, base.faces); };
  for (int i = 1; i <= kNumIbugLandmarks; ++i) {
    if (!binding_of[i] || static_cast<int>(input.landmarks3d.size()) < i ||
        !input.landmarks3d[i - 1]) {
      continue;
    }
    Pair p;
    p.ibug = i;
    p.point = bound_point(*binding_of[i]);
    p.model = p.point.On(base.vertices);
    p.world = *input.landmarks3d[i - 1];
    pairs.push_back(p);
  }
  int num_registered = 0;
  for (const auto& v : input.views) num_registered += v.registered ? 1 : 0;
  if (static_cast<int>(pairs.size()) < options.min_landmarks) {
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
                       std::to_string(input.landmark_map.bindings.size()) +
                       " of the 68 landmarks (" + std::to_string(num_triangulated) +
                       " were triangulated from the photos); bind them with `headfit model "
                       "landmarks MODEL -o landmarks.json` and pass --set "
                       "model.landmarks=landmarks.json");
    }
    throw StageError(
        "calibrate: only " + std::to_string(pairs.size()) +
        " landmarks are both triangulated (landmarks3d.json) and bound on the model; need >= " +
        std::to_string(options.min_landmarks) + ". " + std::to_string(num_registered) +
        " views are registered and " + std::to_string(seen_once) +
        " landmarks were found in one view only (a 3D landmark needs two views): add photos "
        "that see the face from several angles, or check the landmarks stage's overlays");
  }

  // 1. Robust similarity from the landmark pairs.
  const double fixed_scale =
      (input.metric && options.keep_metric_scale) ? input.model_meters_per_unit / 0.001 : 0.0;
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
  std::vector<Pair> inlier_pairs;
  Json rejected_landmarks = Json::array();
  for (size_t k = 0; k < pairs.size(); ++k) {
    if (robust.inliers[k]) {
      inlier_pairs.push_back(pairs[k]);
    } else {
      rejected_landmarks.push_back(pairs[k].ibug);
    }
  }
  Json diag_landmarks = {{"pairs", pairs.size()},
                         {"inliers", robust.num_inliers},
                         {"rejected_ibug", rejected_landmarks},
                         {"rms", robust.rms_inliers},
                         {"rms_rel_height", robust.rms_inliers / (height * robust.transform.scale)},
                         {"scale_fixed", fixed_scale > 0}};

  // 2. Points near the head, then trimmed ICP.
  auto near_head = [&](const Similarity& t, double fraction) {
    std::vector<int> keep;
    if (input.points.cols() == 0) return keep;
    const SurfaceQuery query(t.Apply(base.vertices), base.faces);
    const double gate = fraction * height * t.scale;
    for (int j = 0; j < input.points.cols(); ++j) {
      if (query.Closest(input.points.col(j)).distance < gate) keep.push_back(j);
    }
    return keep;
  };
  auto gather = [&](const std::vector<int>& idx) {
    Eigen::Matrix3Xd p(3, idx.size());
    for (size_t k = 0; k < idx.size(); ++k) p.col(k) = input.points.col(idx[k]);
    return p;
  };
  Eigen::Matrix3Xd head_points = gather(near_head(robust.transform, options.head_gate_fraction));
  Eigen::Matrix3Xd lm_model(3, inlier_pairs.size()), lm_world(3, inlier_pairs.size());
  for (size_t k = 0; k < inlier_pairs.size(); ++k) {
    lm_model.col(k) = inlier_pairs[k].model;
    lm_world.col(k) = inlier_pairs[k].world;
  }
  Similarity world_from_model = robust.transform;
  Json diag_icp = {{"points_total", input.points.cols()}, {"points_near_head", head_points.cols()}};
  if (head_points.cols() >= 3) {
    const IcpResult icp = TrimmedIcp(base, head_points, lm_model, lm_world, robust.transform,
                                     fixed_scale, options.icp);
    world_from_model = icp.transform;
    diag_icp["iterations"] = icp.iterations;
    diag_icp["pairs"] = icp.num_pairs;
    diag_icp["rms_points"] = icp.rms_points;
    diag_icp["rms_landmarks"] = icp.rms_landmarks;
    diag_icp["rms_history"] = icp.rms_history;
    // Re-gate with the refined pose.
    head_points = gather(near_head(world_from_model, options.head_gate_fraction));
  }
  diag_icp["points_used"] = head_points.cols();
  diag_icp["seconds"] = SecondsSince(t_rigid);
  const bool few_points = head_points.cols() < options.min_points;
  if (few_points) {
    warn("only " + std::to_string(head_points.cols()) + " SfM points lie near the head (of " +
         std::to_string(input.points.cols()) + "; need " + std::to_string(options.min_points) +
         " for a free-form fit): the non-rigid step uses the landmarks only, at the stiffest "
         "level, so C stays close to the rigidly aligned O");
  }
  const Vertices rigid_world = world_from_model.Apply(base.vertices);

  // 3. Non-rigid data in the world frame.
  NonrigidData data;
  if (!few_points) data.points = head_points;
  for (const auto& p : inlier_pairs) {
    LandmarkTarget t;
    t.landmark = p.ibug;
    t.point = p.point;
    t.target = p.world;
    t.weight = IsContour(p.ibug) ? options.contour_landmark_weight : 1.0;
    data.landmarks.push_back(t);
  }
  int dropped_2d = 0;
  std::vector<int> views_per_landmark(kNumIbugLandmarks + 1, 0);
  for (size_t v = 0; v < input.views.size(); ++v) {
    const CalibrationView& view = input.views[v];
    if (!view.registered) continue;
    for (int i = 1; i <= kNumIbugLandmarks; ++i) {
      if (!binding_of[i] || static_cast<int>(view.landmarks.size()) < i || !view.landmarks[i - 1]) {
        continue;
      }
      const Eigen::Vector3d& obs = *view.landmarks[i - 1];
      const BoundPoint bp = bound_point(*binding_of[i]);
      const Eigen::Vector3d x = bp.On(rigid_world);
      if (view.ToCamera(x).z() <= 0) continue;
      if ((view.Project(x) - obs.head<2>()).norm() > options.max_landmark_error_px) {
        ++dropped_2d;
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
      ++views_per_landmark[i];
    }
  }
  int silhouette_views = 0;
  for (const auto& view : input.views) silhouette_views += view.registered && view.HasSilhouette();
  std::optional<SilhouetteMatcher> silhouettes;
  if (silhouette_views > 0 && options.nonrigid.silhouette_weight > 0 && !few_points) {
    std::vector<bool> use_vertex;
    if (options.silhouette.region == "face") {
      // Between the chin and the brows, along the model's chin-to-brow axis.
      const auto position = [&](int ibug) -> std::optional<Eigen::Vector3d> {
        if (!binding_of[ibug]) return std::nullopt;
        return bound_point(*binding_of[ibug]).On(base.vertices);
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
        warn(
            "calibrate.silhouette_region 'face' needs the chin (iBUG 9) and brow (18-27) "
            "landmarks in the model's landmark map; using the whole outline");
      }
    }
    silhouettes.emplace(base.faces, input.views, options.silhouette, std::move(use_vertex));
    data.silhouette_rays = [&](const Vertices& current) { return silhouettes->Rays(current); };
  }
  if (dropped_2d > 0) {
    warn(std::to_string(dropped_2d) + " 2D landmarks lie more than " +
         Fmt(options.max_landmark_error_px) +
         " px from the aligned model and were ignored (detector failures?)");
  }

  // 4. Non-rigid ICP.
  const auto t_nonrigid = Clock::now();
  Vertices calibrated_world = rigid_world;
  Json diag_nonrigid = Json::object();
  if (options.rigid_only) {
    diag_nonrigid["skipped"] = "calibrate.rigid_only";
  } else {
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
    Mesh rigid_mesh{rigid_world, base.faces};
    const NonrigidResult nr = DeformNonrigid(rigid_mesh, data, nonrigid);
    for (const auto& w : nr.warnings) result.warnings.push_back(w);
    calibrated_world = nr.vertices;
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
            {"calibrated", &calibrated_world}}) {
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
  }
  diag_nonrigid["seconds"] = SecondsSince(t_nonrigid);

  // 5. Back to the model frame; diagnostics.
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

  // Distance of every vertex of C to the data used (points and landmarks).
  Eigen::Matrix3Xd data_points(3, head_points.cols() + inlier_pairs.size());
  data_points << head_points, lm_world;
  result.distance_to_data = Eigen::VectorXd::Zero(base.num_vertices());
  {
    const PointIndex index(data_points);
    std::vector<int> idx;
    std::vector<double> d2;
    for (int i = 0; i < base.num_vertices(); ++i) {
      index.Nearest(calibrated_world.row(i).transpose(), 1, &idx, &d2);
      result.distance_to_data[i] = std::sqrt(d2[0]) / world_from_model.scale;
    }
  }
  // Point-to-surface residual of the used points, after the rigid and the
  // non-rigid step (model units).
  auto surface_rms = [&](const Vertices& world_vertices) {
    if (head_points.cols() == 0) return 0.0;
    const SurfaceQuery query(world_vertices, base.faces);
    std::vector<double> d;
    for (int j = 0; j < head_points.cols(); ++j)
      d.push_back(query.Closest(head_points.col(j)).distance);
    std::sort(d.begin(), d.end());
    d.resize(std::max<size_t>(1, static_cast<size_t>(0.9 * d.size())));
    double s = 0;
    for (double x : d) s += x * x;
    return std::sqrt(s / d.size()) / world_from_model.scale;
  };
  const double rigid_rms = surface_rms(rigid_world);
  const double final_rms = surface_rms(calibrated_world);

  // Reprojection per view.
  Json diag_views = Json::array();
  for (const auto& view : input.views) {
    if (!view.registered) continue;
    ViewReprojection rep;
    rep.name = view.name;
    double sum = 0, sum_rigid = 0;
    for (int i = 1; i <= kNumIbugLandmarks; ++i) {
      if (!binding_of[i] || static_cast<int>(view.landmarks.size()) < i || !view.landmarks[i - 1]) {
        continue;
      }
      const BoundPoint bp = bound_point(*binding_of[i]);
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
    diag_views.push_back({{"name", rep.name},
                          {"landmarks", rep.num_landmarks},
                          {"rms_px", rep.rms_px},
                          {"max_px", rep.max_px},
                          {"rigid_rms_px", rep.rigid_rms_px}});
    result.reprojection.push_back(rep);
  }
  int multi_view = 0;
  for (int i = 1; i <= kNumIbugLandmarks; ++i) multi_view += views_per_landmark[i] >= 2 ? 1 : 0;
  if (multi_view == 0 && !data.rays.empty()) {
    warn(
        "every 2D landmark was seen in one view only; depth comes from the 3D landmarks and "
        "the point cloud alone");
  }

  result.diagnostics = {{"model_height", height},
                        {"metric", input.metric},
                        {"frame", options.frame},
                        {"data_world_from_model", result.data_world_from_model.ToJson()},
                        {"landmark_alignment", diag_landmarks},
                        {"icp", diag_icp},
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
  Json landmarks = Json::object();
  if (!landmarks_json.empty()) {
    const Json all = ReadJsonFile(landmarks_json);
    CheckImageLandmarksFormat(all, landmarks_json);
    if (!all.contains("images") || !all["images"].is_object()) {
      throw InputError(landmarks_json.string() + ": no \"images\" object");
    }
    landmarks = all["images"];
  }
  std::vector<CalibrationView> views;
  try {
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
      if (landmarks.contains(name) && landmarks[name].contains("landmarks") &&
          landmarks[name]["landmarks"].is_array()) {
        const Json& l = landmarks[name]["landmarks"];
        for (size_t i = 0; i < l.size() && i < kNumIbugLandmarks; ++i) {
          if (l[i].is_null()) continue;
          if (!l[i].is_array() || l[i].size() < 2) {
            throw InputError(landmarks_json.string() + ": image '" + name + "' landmark " +
                             std::to_string(i + 1) + " must be [x, y, confidence] or null");
          }
          v.landmarks[i] = Eigen::Vector3d(l[i][0].get<double>(), l[i][1].get<double>(),
                                           l[i].size() > 2 ? l[i][2].get<double>() : 1.0);
        }
      }
      views.push_back(v);
    }
  } catch (const Json::exception& e) {
    throw InputError(landmarks_json.string() + ": " + e.what());
  }
  return views;
}

std::vector<std::optional<Eigen::Vector3d>> ReadLandmarks3d(const std::filesystem::path& path) {
  return ReadLandmarks3dFile(path).Positions();
}

}  // namespace headfit
