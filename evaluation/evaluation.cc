#include "evaluation/evaluation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <unordered_map>

#include "core/error.h"
#include "core/mesh_query.h"
#include "fitting/fit_outputs.h"
#include "render/camera.h"

namespace headfit {
namespace {

using Eigen::Vector3d;

// Face / side / back by position in the model frame: "face" is in front of
// the head centre and inside the landmarks' frontal bounding box (grown by
// 10%), "back" is behind the centre, the rest is "side".
class RegionClassifier {
 public:
  RegionClassifier(const Mesh& truth, const HeadModel& model) {
    up_ = model.Frame().up.normalized();
    forward_ = (model.Frame().forward - model.Frame().forward.dot(up_) * up_).normalized();
    left_ = up_.cross(forward_);
    centre_ =
        0.5 *
        (truth.vertices.colwise().minCoeff() + truth.vertices.colwise().maxCoeff()).transpose();
    lo_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
    hi_ = -lo_;
    for (const LandmarkBinding& b : model.Landmarks().bindings) {
      const Vector3d p = model.Landmarks().Position(b, truth.vertices, truth.faces) - centre_;
      const Eigen::Vector2d f(p.dot(left_), p.dot(up_));
      lo_ = lo_.cwiseMin(f);
      hi_ = hi_.cwiseMax(f);
    }
    if (lo_.x() <= hi_.x()) {
      const Eigen::Vector2d grow = 0.1 * (hi_ - lo_);
      lo_ -= grow;
      hi_ += grow;
    }
  }
  const char* Region(const Vector3d& point) const {
    const Vector3d p = point - centre_;
    if (p.dot(forward_) < 0.0) return "back";
    const Eigen::Vector2d f(p.dot(left_), p.dot(up_));
    if (f.x() >= lo_.x() && f.x() <= hi_.x() && f.y() >= lo_.y() && f.y() <= hi_.y()) {
      return "face";
    }
    return "side";
  }

 private:
  Vector3d up_, forward_, left_, centre_;
  Eigen::Vector2d lo_, hi_;
};

Json Rmse(double sum_sq, double count) {
  return count > 0 ? Json(std::sqrt(sum_sq / count)) : Json(nullptr);
}

// The face once more after the similarity that maps it best onto the
// truth's face: the shape alone, without the frame (which no photo fixes for
// a model-free C), split into the distance to the truth's surface ("across")
// and the rest ("along": vertices slid over the surface, which photos pin
// only at the landmarks). Fills result[prefix + "_aligned_rmse_rel_face"]
// and its "_across" / "_along" parts.
void EvaluateAlignedFace(const Mesh& mesh, const Mesh& truth,
                         const ExactSurfaceDistance& truth_surface,
                         const std::vector<int>& face_vertices, double head_height,
                         const std::string& prefix, Json& result) {
  const int n = static_cast<int>(face_vertices.size());
  Eigen::Matrix3Xd source(3, n), target(3, n);
  for (int k = 0; k < n; ++k) {
    source.col(k) = mesh.vertices.row(face_vertices[k]).transpose();
    target.col(k) = truth.vertices.row(face_vertices[k]).transpose();
  }
  const Eigen::Matrix4d truth_from_mesh = Eigen::umeyama(source, target, /*with_scaling=*/true);
  double sum = 0.0, across_sum = 0.0;
  for (int k = 0; k < n; ++k) {
    const Vector3d aligned = truth_from_mesh.topLeftCorner<3, 3>() * source.col(k) +
                             truth_from_mesh.topRightCorner<3, 1>();
    const double across = truth_surface.Distance(aligned);
    sum += (aligned - target.col(k)).squaredNorm();
    across_sum += across * across;
  }
  const double along_sum = std::max(0.0, sum - across_sum);
  result[prefix + "_aligned_rmse_rel_face"] = std::sqrt(sum / n) / head_height;
  result[prefix + "_aligned_across_rmse_rel_face"] = std::sqrt(across_sum / n) / head_height;
  result[prefix + "_aligned_along_rmse_rel_face"] = std::sqrt(along_sum / n) / head_height;
}

// Fills result[prefix + "_rmse"] etc. for one mesh; the aligned face figures
// unless `aligned` is false (a mesh only moved by a similarity has C's).
void EvaluateMesh(const Mesh& mesh, const std::string& prefix, const Mesh& truth,
                  const HeadModel& model, const RegionClassifier& regions, double head_height,
                  Json& result, bool aligned = true) {
  std::string method;
  const std::vector<double> distances = DistancesToTruth(mesh, truth, &method);
  const bool per_vertex = method == "per-vertex";
  // Seam copies count once (per-vertex only: the model's weld map).
  std::vector<int> weld;
  if (per_vertex) weld = model.WeldMap();
  const Eigen::VectorXd& importance = model.Importance();
  const bool weighted = per_vertex && importance.size() == mesh.num_vertices();
  // The same mesh against the truth's surface: how far its vertices lie
  // from it, whatever their placement along it. The per-vertex figure also
  // counts vertices slid along the surface, which photos only pin at the
  // landmarks; the gap between the two is that sliding.
  std::optional<ExactSurfaceDistance> surface;
  if (per_vertex && truth.num_faces() > 0) surface.emplace(truth);
  double surface_sum = 0.0, surface_face_sum = 0.0, surface_face_count = 0.0;
  double sum = 0.0, count = 0.0, wsum = 0.0, wtotal = 0.0, max_err = 0.0;
  std::map<std::string, std::pair<double, double>> by_region;
  std::vector<int> face_vertices;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    if (per_vertex && static_cast<size_t>(v) < weld.size() && weld[v] != v) continue;
    const double d = distances[v];
    sum += d * d;
    count += 1.0;
    max_err = std::max(max_err, d);
    if (weighted) {
      wsum += importance[v] * d * d;
      wtotal += importance[v];
    }
    const Vector3d at = per_vertex ? Vector3d(truth.vertices.row(v).transpose())
                                   : Vector3d(mesh.vertices.row(v).transpose());
    const std::string region_name = regions.Region(at);
    if (region_name == "face") face_vertices.push_back(v);
    auto& region = by_region[region_name];
    region.first += d * d;
    region.second += 1.0;
    if (surface) {
      const double to_surface = surface->Distance(mesh.vertices.row(v).transpose());
      surface_sum += to_surface * to_surface;
      if (region_name == "face") {
        surface_face_sum += to_surface * to_surface;
        surface_face_count += 1.0;
      }
    }
  }
  result[prefix + "_rmse"] = Rmse(sum, count);
  result[prefix + "_max_err"] = max_err;
  result[prefix + "_method"] = method;
  if (head_height > 0.0 && count > 0) {
    result[prefix + "_rmse_rel"] = std::sqrt(sum / count) / head_height;
  }
  result[prefix + "_rmse_importance_weighted"] =
      weighted && wtotal > 0 ? Json(std::sqrt(wsum / wtotal)) : Json(nullptr);
  Json region_json = Json::object();
  for (const char* name : {"face", "side", "back"}) {
    const auto it = by_region.find(name);
    region_json[name] = it == by_region.end()
                            ? Json({{"rmse", nullptr}, {"points", 0}})
                            : Json({{"rmse", Rmse(it->second.first, it->second.second)},
                                    {"points", static_cast<int>(it->second.second)}});
    region_json[name]["rmse_rel"] =
        region_json[name]["rmse"].is_number() && head_height > 0.0
            ? Json(region_json[name]["rmse"].get<double>() / head_height)
            : Json(nullptr);
  }
  result["regions"][prefix] = region_json;
  // Issue 7 measures C on the face, where the photos carry the most data.
  result[prefix + "_rmse_rel_face"] = region_json["face"]["rmse_rel"];
  if (aligned && surface && head_height > 0.0 && face_vertices.size() >= 3) {
    EvaluateAlignedFace(mesh, truth, *surface, face_vertices, head_height, prefix, result);
  }
  if (surface && head_height > 0.0 && count > 0) {
    result[prefix + "_surface_rmse_rel"] = std::sqrt(surface_sum / count) / head_height;
    result[prefix + "_surface_rmse_rel_face"] =
        surface_face_count > 0
            ? Json(std::sqrt(surface_face_sum / surface_face_count) / head_height)
            : Json(nullptr);
  }
}

// The same for a stage's output file; a missing file leaves null figures and
// a message in result["missing"]. Returns the mesh read, if any.
std::optional<Mesh> EvaluateMeshFile(const std::filesystem::path& path, const std::string& prefix,
                                     const std::string& stage, const Mesh& truth,
                                     const HeadModel& model, const RegionClassifier& regions,
                                     double head_height, Json& result) {
  result[prefix + "_rmse"] = nullptr;
  result[prefix + "_rmse_rel"] = nullptr;
  if (!std::filesystem::exists(path)) {
    result["missing"].push_back(path.string() + " not found: run `headfit " + stage + "` first");
    return std::nullopt;
  }
  Mesh mesh = ReadMesh(path);
  EvaluateMesh(mesh, prefix, truth, model, regions, head_height, result);
  return mesh;
}

// fit/pose.json's similarity (C_model_frame = scale * rotation * C +
// translation) applied to C, or nullopt without a pose file.
std::optional<Mesh> PoseCalibrated(const std::filesystem::path& pose_path, Mesh calibrated) {
  if (!std::filesystem::exists(pose_path)) return std::nullopt;
  const Eigen::Matrix4d m =
      SimilarityFromObject(ReadJsonFile(pose_path), pose_path.string(), "pose");
  calibrated.vertices = ((calibrated.vertices * m.topLeftCorner<3, 3>().transpose()).rowwise() +
                         m.topRightCorner<3, 1>().transpose())
                            .eval();
  return calibrated;
}

// Extent of the truth mesh along the model's up axis.
double HeadHeight(const Mesh& truth, const HeadModel& model) {
  const Eigen::VectorXd heights = truth.vertices * model.Frame().up.normalized();
  return heights.size() > 0 ? heights.maxCoeff() - heights.minCoeff() : 0.0;
}

}  // namespace

void EvaluateMeshAgainstTruth(const Mesh& mesh, const std::string& prefix, const Mesh& truth,
                              const HeadModel& model, Json* result) {
  if (!result->contains("regions")) (*result)["regions"] = Json::object();
  EvaluateMesh(mesh, prefix, truth, model, RegionClassifier(truth, model), HeadHeight(truth, model),
               *result);
}

Mesh ReadTruthMesh(const std::filesystem::path& truth_json, const Json& truth) {
  return ReadMesh(truth_json.parent_path() / truth.value("mesh", std::string("truth.obj")));
}

std::vector<double> DistancesToTruth(const Mesh& query, const Mesh& truth, std::string* method) {
  std::vector<double> distances(static_cast<size_t>(query.num_vertices()));
  if (query.num_vertices() == truth.num_vertices()) {
    if (method) *method = "per-vertex";
    for (int v = 0; v < query.num_vertices(); ++v) {
      distances[v] = (query.vertices.row(v) - truth.vertices.row(v)).norm();
    }
    return distances;
  }
  if (method) *method = "point-to-surface";
  if (truth.num_faces() == 0) throw InputError("eval: truth.obj has no faces");
  const ExactSurfaceDistance grid(truth);
  for (int v = 0; v < query.num_vertices(); ++v) {
    distances[v] = grid.Distance(query.vertices.row(v).transpose());
  }
  return distances;
}

std::filesystem::path ResolveTruthModel(const std::filesystem::path& truth_json) {
  const Json truth = ReadJsonFile(truth_json);
  if (!truth.contains("model") || !truth["model"].is_string()) {
    throw InputError(truth_json.string() + ": no \"model\" entry");
  }
  const std::filesystem::path model = truth["model"].get<std::string>();
  if (std::filesystem::exists(model)) return model;
  if (truth.contains("model_from_truth_dir") && truth["model_from_truth_dir"].is_string()) {
    const std::filesystem::path beside =
        truth_json.parent_path() / truth["model_from_truth_dir"].get<std::string>();
    if (std::filesystem::exists(beside)) return beside;
  }
  const std::filesystem::path beside = truth_json.parent_path() / model;
  if (model.is_relative() && std::filesystem::exists(beside)) return beside;
  throw InputError(truth_json.string() + ": model '" + model.string() +
                   "' not found (as given, nor relative to the truth file)");
}

Json EvaluateAgainstTruth(const std::filesystem::path& work_dir,
                          const std::filesystem::path& truth_json, const HeadModel& model) {
  const Json truth = ReadJsonFile(truth_json);
  if (!truth.contains("params") || !truth["params"].is_object()) {
    throw InputError(truth_json.string() + ": no \"params\" object");
  }
  const Mesh truth_mesh = ReadTruthMesh(truth_json, truth);
  Json result = {{"truth", truth_json.string()},
                 {"work_dir", work_dir.string()},
                 {"model", model.Name()},
                 {"missing", Json::array()}};

  const double head_height = HeadHeight(truth_mesh, model);
  result["head_height"] = head_height;
  result["units"] = model.Frame().units;

  // Parameters.
  result["param_mae"] = nullptr;
  result["param_max_err"] = nullptr;
  const std::filesystem::path params_path = work_dir / "fit" / "params.json";
  if (!std::filesystem::exists(params_path)) {
    result["missing"].push_back(params_path.string() + " not found: run `headfit fit` first");
  } else {
    const FitParamsFile fitted = ReadFitParamsFile(params_path);
    Json errors = Json::object();
    double sum = 0.0, max_err = 0.0;
    int count = 0;
    for (const auto& [name, value] : truth["params"].items()) {
      const int k = model.FindParam(name);
      if (k >= 0 && !model.Params()[k].fitted) continue;
      const auto fitted_value = fitted.params.find(name);
      if (fitted_value == fitted.params.end()) {
        result["missing"].push_back(params_path.string() + ": no value for parameter '" + name +
                                    "'");
        errors[name] = nullptr;
        continue;
      }
      const double err = std::abs(fitted_value->second - value.get<double>());
      errors[name] = err;
      sum += err;
      max_err = std::max(max_err, err);
      ++count;
    }
    result["param_errors"] = errors;
    result["param_count"] = count;
    if (count > 0) {
      result["param_mae"] = sum / count;
      result["param_max_err"] = max_err;
    }
    // The same over the parameters the fit itself called identifiable: the
    // ones whose error the data could have bounded.
    if (fitted.identifiability.is_object()) {
      double identifiable_sum = 0.0;
      int identifiable_count = 0;
      // Whether the reported uncertainty covers the error: |error| <= 2 u
      // (an undetermined parameter's u is infinite and covers anything).
      int covered = 0, with_uncertainty = 0;
      Json weak = Json::array();
      for (const auto& [name, error] : errors.items()) {
        if (!error.is_number() || !fitted.identifiability.contains(name)) continue;
        const Json& id = fitted.identifiability[name];
        if (id.is_object() && id.value("identifiable", true)) {
          identifiable_sum += error.get<double>();
          ++identifiable_count;
        } else {
          weak.push_back(name);
        }
        if (id.is_object() && id.contains("uncertainty")) {
          ++with_uncertainty;
          const Json& u = id["uncertainty"];
          covered += u.is_null() || (u.is_number() && error.get<double>() <= 2.0 * u.get<double>());
        }
      }
      if (with_uncertainty > 0) {
        result["uncertainty_covered"] = covered;
        result["uncertainty_count"] = with_uncertainty;
        result["uncertainty_coverage"] = static_cast<double>(covered) / with_uncertainty;
      }
      result["param_count_identifiable"] = identifiable_count;
      result["param_mae_identifiable"] =
          identifiable_count > 0 ? Json(identifiable_sum / identifiable_count) : Json(nullptr);
      result["params_not_identifiable"] = weak;
    }
  }

  const RegionClassifier regions(truth_mesh, model);
  result["regions"] = Json::object();
  EvaluateMeshFile(work_dir / "fit" / "fitted.obj", "fitted", "fit", truth_mesh, model, regions,
                   head_height, result);
  const std::optional<Mesh> calibrated =
      EvaluateMeshFile(work_dir / "calibrate" / "calibrated.obj", "calibrated", "calibrate",
                       truth_mesh, model, regions, head_height, result);
  // The fit's refinement (its registration from T(alpha), when it ran):
  // not model-free like C, so not issue 7's figure, but the mesh the final
  // fit was made to.
  if (std::filesystem::exists(work_dir / "fit" / "refined.obj")) {
    EvaluateMeshFile(work_dir / "fit" / "refined.obj", "refined", "fit", truth_mesh, model, regions,
                     head_height, result);
  }
  // C in the frame the fit found for it: calibrate places C by a Procrustes
  // fit to O, whose unseen regions stay in C, so when the morphs move the face
  // against the rest of the head C's frame is off by a similarity that only
  // the model can tell; this separates that from C's shape error.
  if (calibrated) {
    if (auto posed = PoseCalibrated(work_dir / "fit" / "pose.json", *calibrated)) {
      EvaluateMesh(*posed, "calibrated_posed", truth_mesh, model, regions, head_height, result,
                   /*aligned=*/false);
    }
  }
  return result;
}

}  // namespace headfit
