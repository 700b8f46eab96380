#include "pipeline/quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/core.hpp>
#include <ostream>
#include <set>
#include <vector>

#include "calibration/landmarks.h"
#include "calibration/reconstruct_files.h"
#include "calibration/reconstruction.h"
#include "calibration/rigid_alignment.h"
#include "core/config.h"
#include "core/error.h"
#include "core/log.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "fitting/fit_outputs.h"
#include "pipeline/calibrate_files.h"
#include "pipeline/workspace.h"
#include "render/camera.h"
#include "render/image_codec.h"
#include "render/rasterizer.h"

namespace headfit {
namespace {

// 0-based iBUG indices: 0..16 the jaw's outline, 17..67 the inner points;
// 36 and 45 the outer eye corners.
constexpr int kFirstInner = 17;
constexpr int kLeftEyeOuter = 36;
constexpr int kRightEyeOuter = 45;

std::optional<double> Median(std::vector<double> values) {
  if (values.empty()) return std::nullopt;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  double median = values[mid];
  if (values.size() % 2 == 0) {
    median = 0.5 * (median + *std::max_element(values.begin(), values.begin() + mid));
  }
  return median;
}

Json OrNull(const std::optional<double>& value) { return value ? Json(*value) : Json(); }

std::string Format(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

std::filesystem::path Required(const std::filesystem::path& work_dir, const std::string& stage,
                               const std::string& file) {
  const std::filesystem::path path = work_dir / stage / file;
  if (!std::filesystem::exists(path)) {
    throw StageError(path.string() + " not found: run `headfit " + stage + " " +
                     work_dir.string() + "` (or `headfit run`) first");
  }
  return path;
}

struct ViewFigures {
  std::vector<double> inner_px, jaw_px;
  int hidden = 0;
  std::optional<double> eye_distance_px;
  std::optional<double> iou;
};

ViewFigures MeasureView(const RegisteredCamera& registered, const ImageLandmarks& detected,
                        const std::vector<std::optional<Eigen::Vector3d>>& model_landmarks,
                        const Vertices& world, const Faces& faces, const cv::Mat& head_mask,
                        const QualityOptions& options) {
  const CameraIntrinsics& k = registered.intrinsics;
  PinholeCamera camera;
  camera.width = k.width;
  camera.height = k.height;
  camera.fx = k.fx;
  camera.fy = k.fy;
  camera.cx = k.cx;
  camera.cy = k.cy;
  camera.camera_from_world = registered.camera_from_world;
  RasterOptions raster_options;
  raster_options.threads = 1;  // views run in parallel
  const RasterBuffers buffers = Rasterize(camera, world, faces, raster_options);

  ViewFigures figures;
  for (int i = 0; i < kNumLandmarks; ++i) {
    if (!detected.points[i] || !model_landmarks[i]) continue;
    const Eigen::Vector3d p = camera.ToCamera(*model_landmarks[i]);
    if (p.z() <= 0) continue;
    const Eigen::Vector2d pinhole = camera.ProjectCamera(p);
    const int x = static_cast<int>(std::lround(pinhole.x()));
    const int y = static_cast<int>(std::lround(pinhole.y()));
    if (x >= 0 && y >= 0 && x < buffers.width && y < buffers.height && buffers.Covered(x, y) &&
        buffers.DepthAt(x, y) < p.z() * (1.0 - options.hidden_depth_rel)) {
      ++figures.hidden;  // the far side of a turned head: no evidence either way
      continue;
    }
    const double error = (k.Project(p) - detected.points[i]->xy).norm();
    (i < kFirstInner ? figures.jaw_px : figures.inner_px).push_back(error);
  }
  if (detected.points[kLeftEyeOuter] && detected.points[kRightEyeOuter]) {
    figures.eye_distance_px =
        (detected.points[kLeftEyeOuter]->xy - detected.points[kRightEyeOuter]->xy).norm();
  }
  if (!head_mask.empty() && head_mask.cols == buffers.width && head_mask.rows == buffers.height) {
    long long both = 0, either = 0;
    for (int y = 0; y < buffers.height; ++y) {
      const uint8_t* mask_row = head_mask.ptr<uint8_t>(y);
      for (int x = 0; x < buffers.width; ++x) {
        const bool in_mask = mask_row[x] > 127;
        const bool in_model = buffers.Covered(x, y);
        both += in_mask && in_model;
        either += in_mask || in_model;
      }
    }
    if (either > 0) figures.iou = static_cast<double>(both) / either;
  }
  return figures;
}

}  // namespace

Vertices PlaceFittedInPhotos(const Mesh& fitted, const Mesh& calibrated,
                             const Eigen::Matrix4d& world_from_model) {
  Vertices model = fitted.vertices;
  if (calibrated.num_vertices() == fitted.num_vertices()) {
    Similarity onto_c;
    if (EstimateSimilarity(fitted.vertices.transpose(), calibrated.vertices.transpose(),
                           Eigen::VectorXd(), 0.0, &onto_c)) {
      model = onto_c.Apply(fitted.vertices);
    }
  }
  Vertices world(model.rows(), 3);
  for (Eigen::Index v = 0; v < model.rows(); ++v) {
    const Eigen::Vector3d p = model.row(v).transpose();
    world.row(v) =
        (world_from_model.topLeftCorner<3, 3>() * p + world_from_model.topRightCorner<3, 1>())
            .transpose();
  }
  return world;
}

void QualityOptions::Check() const {
  CheckOption(good_inner_rel > 0 && poor_inner_rel >= good_inner_rel, "quality",
              "needs 0 < good_inner_rel <= poor_inner_rel");
  CheckOption(poor_iou >= 0 && good_iou >= poor_iou && good_iou <= 1, "quality",
              "needs 0 <= poor_iou <= good_iou <= 1");
  CheckOption(hidden_depth_rel >= 0, "quality", "needs hidden_depth_rel >= 0");
}

Json EvaluateWithoutTruth(const std::filesystem::path& work_dir, const HeadModel& model,
                          const QualityOptions& options) {
  options.Check();
  const Mesh fitted = ReadMesh(Required(work_dir, "fit", "fitted.obj"));
  const std::filesystem::path alignment_path = Required(work_dir, "calibrate", "alignment.json");
  const Eigen::Matrix4d world_from_model =
      ReadAlignmentFile(alignment_path).world_from_model.Matrix();
  const Mesh calibrated = ReadMesh(Required(work_dir, "calibrate", "calibrated.obj"));
  const auto cameras =
      RegisteredCameras(ReadCamerasFile(Required(work_dir, "reconstruct", "cameras.json")));
  const std::filesystem::path landmarks_path = Required(work_dir, "landmarks", "landmarks.json");
  const auto landmarks = ReadLandmarksFile(landmarks_path);
  const Vertices world = PlaceFittedInPhotos(fitted, calibrated, world_from_model);
  std::vector<std::optional<Eigen::Vector3d>> model_landmarks(kNumLandmarks);
  const LandmarkMap map = model.Landmarks();
  for (const LandmarkBinding& b : map.bindings) {
    if (b.ibug_index < 1 || b.ibug_index > kNumLandmarks) continue;
    model_landmarks[b.ibug_index - 1] = map.Position(b, world, fitted.faces);
  }

  std::vector<std::string> names;
  for (const auto& [name, camera] : cameras) {
    if (landmarks.count(name)) names.push_back(name);
  }
  // Detections the geometry did not support (reconstruct's guidance kept
  // none of their points): a wrong detection says nothing about the fit.
  std::set<std::string> unsupported;
  const std::filesystem::path guided_path = work_dir / "reconstruct" / "landmarks.json";
  if (std::filesystem::exists(guided_path)) {
    const auto guided = ReadLandmarksFile(guided_path);
    for (const auto& name : names) {
      const auto it = guided.find(name);
      if (it != guided.end() && it->second.Empty() && !landmarks.at(name).Empty()) {
        unsupported.insert(name);
      }
    }
  }
  std::vector<ViewFigures> figures(names.size());
  ParallelFor(static_cast<int>(names.size()), 0, [&](int v) {
    const ImageLandmarks& detected = landmarks.at(names[v]);
    cv::Mat mask;
    if (!detected.silhouette.empty()) {
      try {
        mask = ReadGrayImage(landmarks_path.parent_path() / detected.silhouette);
      } catch (const InputError&) {
        // No IoU for this view.
      }
    }
    figures[v] = MeasureView(cameras.at(names[v]), detected, model_landmarks, world,
                             fitted.faces, mask, options);
  });

  Json views = Json::array();
  std::vector<double> inner_px, inner_rel, jaw_rel, ious;
  int num_guessed = 0;
  for (size_t v = 0; v < names.size(); ++v) {
    const ViewFigures& f = figures[v];
    // Landmarks placed in the face box of the neighbouring views, where the
    // detector found no face, or that the geometry does not support: a
    // guess, not a measurement of this photo.
    const bool guessed = landmarks.at(names[v]).detector == "neighbours" ||
                         unsupported.count(names[v]) > 0;
    const std::optional<double> inner = Median(f.inner_px);
    const std::optional<double> jaw = Median(f.jaw_px);
    Json view = {{"name", names[v]},
                 {"backend", landmarks.at(names[v]).backend},
                 {"detector", landmarks.at(names[v]).detector},
                 {"inner_count", f.inner_px.size()},
                 {"inner_median_px", OrNull(inner)},
                 {"inner_max_px", f.inner_px.empty()
                                      ? Json()
                                      : Json(*std::max_element(f.inner_px.begin(),
                                                               f.inner_px.end()))},
                 {"jaw_count", f.jaw_px.size()},
                 {"jaw_median_px", OrNull(jaw)},
                 {"jaw_max_px",
                  f.jaw_px.empty() ? Json()
                                   : Json(*std::max_element(f.jaw_px.begin(), f.jaw_px.end()))},
                 {"hidden", f.hidden},
                 {"eye_distance_px", OrNull(f.eye_distance_px)},
                 {"silhouette_iou", OrNull(f.iou)},
                 {"guessed_landmarks", guessed},
                 {"unsupported_by_geometry", unsupported.count(names[v]) > 0}};
    if (f.iou) ious.push_back(*f.iou);
    if (guessed) {
      ++num_guessed;
      views.push_back(view);
      continue;
    }
    if (inner) inner_px.push_back(*inner);
    if (f.eye_distance_px && *f.eye_distance_px > 0) {
      if (inner) {
        view["inner_median_rel"] = *inner / *f.eye_distance_px;
        inner_rel.push_back(*inner / *f.eye_distance_px);
      }
      if (jaw) {
        view["jaw_median_rel"] = *jaw / *f.eye_distance_px;
        jaw_rel.push_back(*jaw / *f.eye_distance_px);
      }
    }
    views.push_back(view);
  }

  Json result = {{"format", "headfit-quality/1"},
                 {"views", views},
                 {"num_views", names.size()},
                 {"num_views_guessed_landmarks", num_guessed},
                 {"inner_median_px", OrNull(Median(inner_px))},
                 {"inner_median_rel", OrNull(Median(inner_rel))},
                 {"jaw_median_rel", OrNull(Median(jaw_rel))},
                 {"silhouette_iou_median", OrNull(Median(ious))}};
  // The verdict: the worse of the two grades that could be measured.
  const std::optional<double> rel = Median(inner_rel);
  const std::optional<double> iou = Median(ious);
  int grade = -1;  // 0 good, 1 fair, 2 poor
  if (rel) grade = std::max(grade, *rel <= options.good_inner_rel ? 0 : *rel <= options.poor_inner_rel ? 1 : 2);
  if (iou) grade = std::max(grade, *iou >= options.good_iou ? 0 : *iou >= options.poor_iou ? 1 : 2);
  const char* verdicts[] = {"good", "fair", "poor"};
  std::string line = grade < 0 ? "unknown" : verdicts[grade];
  line += ":";
  if (Median(inner_px)) {
    line += " inner landmarks " + Format("%.1f", *Median(inner_px)) + " px median";
    if (rel) line += " (" + Format("%.3f", *rel) + " of the eye distance)";
  } else {
    line += " no landmark to compare";
  }
  if (iou) line += ", silhouette IoU " + Format("%.2f", *iou);
  line += ", " + std::to_string(names.size()) + " views";
  if (num_guessed > 0) {
    line += " (" + std::to_string(num_guessed) + " with guessed or unsupported landmarks left out of the landmark figures)";
  }
  result["verdict"] = grade < 0 ? "unknown" : verdicts[grade];
  result["verdict_line"] = line;
  return result;
}

Json LeaveOneViewOut(const std::filesystem::path& work_dir, const Config& config) {
  namespace fs = std::filesystem;
  const std::map<std::string, double> full =
      ReadFitParamsFile(Required(work_dir, "fit", "params.json")).params;
  const CamerasFile cameras = ReadCamerasFile(Required(work_dir, "reconstruct", "cameras.json"));
  const ImageLandmarksFile landmarks =
      ReadImageLandmarksFile(Required(work_dir, "landmarks", "landmarks.json"));
  std::vector<std::string> views;
  for (const auto& [name, camera] : cameras.images) {
    if (camera.registered) views.push_back(name);
  }
  const fs::path scratch = work_dir / "eval_loo.tmp";
  fs::remove_all(scratch);
  const WorkspaceInfo info = ReadWorkspaceInfo(work_dir);
  std::map<std::string, std::vector<double>> values;
  for (const auto& [name, alpha] : full) values[name].push_back(alpha);
  Json folds = Json::array();
  const Verbosity verbosity = GetVerbosity();
  {
    Progress progress("leave one view out", static_cast<int>(views.size()));
    for (const std::string& view : views) {
      const fs::path fold = scratch / "fold";
      fs::remove_all(fold);
      WriteWorkspaceInfo(fold, info);
      // What calibrate reads (not COLMAP's own folder), and the manifests
      // that say those stages are done.
      for (const auto& [stage, files] :
           std::vector<std::pair<std::string, std::vector<std::string>>>{
               {"ingest", {"images.json", "manifest.json"}},
               {"landmarks", {"landmarks.json", "manifest.json", "silhouettes"}},
               {"reconstruct",
                {"cameras.json", "points.ply", "landmarks3d.json", "landmarks.json",
                 "manifest.json"}}}) {
        fs::create_directories(fold / stage);
        for (const std::string& file : files) {
          if (!fs::exists(work_dir / stage / file)) continue;
          fs::copy(work_dir / stage / file, fold / stage / file, fs::copy_options::recursive);
        }
      }
      CamerasFile fold_cameras = cameras;
      fold_cameras.images[view] = CameraEntry{};  // not registered
      WriteCamerasFile(fold / "reconstruct" / "cameras.json", fold_cameras);
      // The view keeps its entry (its size, which detector ran) without
      // landmarks or silhouette, as a photo in which no face was found.
      ImageLandmarksFile fold_landmarks = landmarks;
      ImageLandmarks& left_out = fold_landmarks.images[view].landmarks;
      left_out.points.assign(kNumLandmarks, std::nullopt);
      left_out.silhouette.clear();
      WriteImageLandmarksFile(fold / "landmarks" / "landmarks.json", fold_landmarks);
      // The landmarks calibrate uses (after reconstruct's guidance), without
      // the view left out either.
      const fs::path guided = fold / "reconstruct" / "landmarks.json";
      if (fs::exists(guided)) {
        ImageLandmarksFile fold_guided = ReadImageLandmarksFile(guided);
        const auto entry = fold_guided.images.find(view);
        if (entry != fold_guided.images.end()) {
          entry->second.landmarks.points.assign(kNumLandmarks, std::nullopt);
        }
        WriteImageLandmarksFile(guided, fold_guided);
      }

      SetVerbosity(Verbosity::kQuiet);
      Json fold_result = {{"view", view}};
      try {
        RunStage(fold, "calibrate", config, /*force=*/true);
        RunStage(fold, "fit", config, /*force=*/true);
        const FitParamsFile params = ReadFitParamsFile(fold / "fit" / "params.json");
        double largest = 0;
        for (const auto& [name, alpha] : params.params) {
          values[name].push_back(alpha);
          largest = std::max(largest, std::abs(alpha - full.at(name)));
        }
        fold_result["largest_change"] = largest;
      } catch (const std::runtime_error& e) {  // a fold that cannot calibrate
        fold_result["error"] = e.what();
      }
      SetVerbosity(verbosity);
      folds.push_back(fold_result);
      progress.Step();
    }
  }
  fs::remove_all(scratch);

  Json spread = Json::object();
  std::string worst;
  double largest = 0;
  for (const auto& [name, v] : values) {
    const double s = *std::max_element(v.begin(), v.end()) - *std::min_element(v.begin(), v.end());
    spread[name] = s;
    if (s > largest || worst.empty()) {
      largest = s;
      worst = name;
    }
  }
  return {{"folds", folds},
          {"spread", spread},
          {"largest_spread", largest},
          {"least_stable", worst}};
}

void AddStability(const Json& loo, Json* quality) {
  (*quality)["leave_one_view_out"] = loo;
  std::string line = quality->value("verdict_line", std::string());
  line += ", parameters stable to " + Format("%.3f", loo.value("largest_spread", 0.0)) +
          " leaving one view out (least stable: " + loo.value("least_stable", std::string()) + ")";
  (*quality)["verdict_line"] = line;
}

void PrintQuality(const Json& quality, std::ostream& out) {
  const auto figure = [](const Json& value, const char* format) {
    return value.is_number() ? Format(format, value.get<double>()) : std::string("n/a");
  };
  out << "view                  inner px (median/max)  rel     jaw px (median/max)  rel     "
         "IoU   hidden\n";
  // (guess): landmarks from the neighbouring views' face box, not in the medians.
  for (const Json& view : quality.value("views", Json::array())) {
    char line[256];
    std::snprintf(line, sizeof(line), "%-21s %7s / %-7s        %-7s %7s / %-7s      %-7s %-5s %d%s\n",
                  view.value("name", "").c_str(),
                  figure(view["inner_median_px"], "%.1f").c_str(),
                  figure(view["inner_max_px"], "%.1f").c_str(),
                  figure(view.value("inner_median_rel", Json()), "%.3f").c_str(),
                  figure(view["jaw_median_px"], "%.1f").c_str(),
                  figure(view["jaw_max_px"], "%.1f").c_str(),
                  figure(view.value("jaw_median_rel", Json()), "%.3f").c_str(),
                  figure(view["silhouette_iou"], "%.2f").c_str(), view.value("hidden", 0),
                  view.value("guessed_landmarks", false) ? "  (guess)" : "");
    out << line;
  }
  out << "quality: " << quality.value("verdict_line", std::string("unknown")) << "\n";
}

}  // namespace headfit
