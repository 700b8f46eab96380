// The `calibrate` stage: O -> C (calibration/calibrate.h) from the files of
// the landmarks and reconstruct stages, plus its diagnostics: alignment.json,
// distance.ply (per-vertex distance to the data as a heat map),
// reprojection.json and one overlay JPEG per registered view.
#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/head_segmentation.h"
#include "calibration/image_set.h"
#include "calibration/landmarks.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "pipeline/calibrate_files.h"
#include "pipeline/stage.h"
#include "render/image_codec.h"

namespace headfit {

namespace {

// C's edges (faces turned towards the camera) and the landmarks over the photo.
void WriteOverlay(const std::filesystem::path& photo, const std::filesystem::path& out,
                  const CalibrationView& view, const Vertices& world, const Faces& faces,
                  const std::vector<std::optional<Eigen::Vector3d>>& model_landmarks) {
  cv::Mat image;
  try {
    image = ReadBgrImage(photo);
  } catch (const InputError& e) {
    LogWarning(std::string("calibrate: ") + e.what() + "; no overlay for it");
    return;
  }
  const Eigen::Vector3d center = view.Center();
  cv::Mat lines = image.clone();
  const double diag = std::hypot(image.cols, image.rows);
  const int thickness = std::max(1, static_cast<int>(std::lround(diag / 1500.0)));
  auto pixel = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d px = view.Project(p);
    return cv::Point2d(px.x(), px.y());
  };
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = world.row(faces(f, 0)), b = world.row(faces(f, 1)),
                          c = world.row(faces(f, 2));
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    const Eigen::Vector3d centroid = (a + b + c) / 3.0;
    if (normal.dot(center - centroid) <= 0) continue;  // back face
    if (view.ToCamera(a).z() <= 0 || view.ToCamera(b).z() <= 0 || view.ToCamera(c).z() <= 0) {
      continue;
    }
    const cv::Point2d pa = pixel(a), pb = pixel(b), pc = pixel(c);
    // Fixed-point (shift 4) keeps sub-pixel positions with anti-aliasing.
    auto line = [&](const cv::Point2d& p, const cv::Point2d& q) {
      cv::line(lines, cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)),
               cv::Point(cvRound(q.x * 16), cvRound(q.y * 16)), cv::Scalar(255, 220, 0), thickness,
               cv::LINE_AA, 4);
    };
    line(pa, pb);
    line(pb, pc);
    line(pc, pa);
  }
  cv::addWeighted(lines, 0.45, image, 0.55, 0.0, image);
  // The silhouette C's outline was fitted to.
  if (view.HasSilhouette() && view.width == image.cols && view.height == image.rows) {
    const cv::Mat mask(view.height, view.width, CV_8U,
                       const_cast<uint8_t*>(view.silhouette.data()));
    DrawMaskOutline(image, mask, cv::Scalar(255, 0, 255), thickness);
  }
  const int radius = std::max(2, static_cast<int>(diag / 400.0));
  for (int i = 0; i < kNumIbugLandmarks; ++i) {
    if (i < static_cast<int>(view.landmarks.size()) && view.landmarks[i]) {
      const Eigen::Vector3d& o = *view.landmarks[i];
      cv::circle(image, cv::Point2d(o.x(), o.y()), radius, cv::Scalar(0, 200, 0), thickness,
                 cv::LINE_AA);
    }
    if (model_landmarks[i] && view.ToCamera(*model_landmarks[i]).z() > 0) {
      const cv::Point2d p = pixel(*model_landmarks[i]);
      cv::drawMarker(image, p, cv::Scalar(0, 0, 255), cv::MARKER_CROSS, 2 * radius, thickness,
                     cv::LINE_AA);
    }
  }
  WriteImageAtomic(out, image);
}

// The head masks the landmarks stage wrote ("silhouette" of an image's
// entry in landmarks.json, relative to that file) into the views; returns
// the mask files read. A mask of the wrong size is left out with a warning.
std::vector<std::filesystem::path> LoadSilhouettes(const std::filesystem::path& landmarks_json,
                                                   std::vector<CalibrationView>* views) {
  std::vector<std::filesystem::path> files;
  const std::map<std::string, ImageLandmarks> images = ReadLandmarksFile(landmarks_json);
  for (CalibrationView& view : *views) {
    const auto it = images.find(view.name);
    if (!view.registered || it == images.end() || it->second.silhouette.empty()) continue;
    const std::filesystem::path path = landmarks_json.parent_path() / it->second.silhouette;
    cv::Mat mask;
    try {
      mask = ReadGrayImage(path);
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()) + ": the silhouette mask of " + view.name);
    }
    if ((view.width > 0 && mask.cols != view.width) ||
        (view.height > 0 && mask.rows != view.height)) {
      LogWarning("calibrate: " + path.string() + " is " + std::to_string(mask.cols) + "x" +
                 std::to_string(mask.rows) + ", the photo " + std::to_string(view.width) + "x" +
                 std::to_string(view.height) + "; no silhouette term for this view");
      continue;
    }
    view.width = mask.cols;
    view.height = mask.rows;
    view.silhouette.resize(static_cast<size_t>(mask.cols) * mask.rows);
    for (int y = 0; y < mask.rows; ++y) {
      const uint8_t* row = mask.ptr<uint8_t>(y);
      std::copy(row, row + mask.cols, view.silhouette.begin() + static_cast<size_t>(y) * mask.cols);
    }
    files.push_back(path);
  }
  return files;
}

}  // namespace

CalibrationInput ReadCalibrationInput(StageContext& context, const CalibrateOptions& options) {
  const HeadModel& model = context.Model();
  CalibrationInput input;
  input.base = model.EvaluateMesh(model.NeutralAlpha());
  input.landmark_map = model.Landmarks();
  const ModelFrame& frame = model.Frame();
  input.model_meters_per_unit = frame.meters_per_unit;
  // Head height as the evaluation measures it: extent along the model's up
  // (of O, so that every fraction of it means the same for any template).
  const Eigen::VectorXd along_up = input.base.vertices * frame.up.normalized();
  input.model_height = along_up.maxCoeff() - along_up.minCoeff();

  const auto cameras_path = context.UpstreamOutput("reconstruct", "cameras.json");
  const auto points_path = context.UpstreamOutput("reconstruct", "points.ply");
  const auto landmarks3d_path = context.UpstreamOutput("reconstruct", "landmarks3d.json");
  // The landmarks as reconstruct used them (guided by the geometry); the
  // head masks stay beside the landmarks stage's file.
  const auto landmarks_path = context.UpstreamOutput("landmarks", "landmarks.json");
  input.views = ReadViews(cameras_path, context.UpstreamOutput("reconstruct", "landmarks.json"),
                          &input.metric);
  if (options.nonrigid.silhouette_weight > 0) {
    for (const auto& path : LoadSilhouettes(landmarks_path, &input.views)) context.AddInput(path);
  }
  input.points = ReadPlyPoints(points_path);
  input.landmarks3d = ReadLandmarks3d(landmarks3d_path);
  const std::vector<CalibrationView> detected = ReadViews(cameras_path, landmarks_path, nullptr);
  input.detected_landmark_noise_px =
      MedianLandmarkObservationErrorPx(input.landmarks3d, detected, options.max_landmark_error_px);
  return input;
}

void RunCalibrateStage(StageContext& context) {
  const CalibrateOptions options = CalibrateOptions::FromConfig(*context.config);
  const CalibrationInput input = ReadCalibrationInput(context, options);
  const ModelFrame& frame = context.Model().Frame();
  LogInfo("calibrate: " + std::to_string(input.points.cols()) + " SfM points, " +
          std::to_string(input.views.size()) + " views, world " +
          (input.metric ? "metric (mm)" : "in arbitrary units"));

  const CalibrationResult result = Calibrate(input, options);
  const std::filesystem::path& dir = context.stage_dir;
  WriteMesh(dir / "calibrated.obj", result.calibrated);

  // Heat map of the distance to the data, clipped at 2% of the head height.
  VertexAttributes attributes;
  attributes.scalars.push_back({"distance", result.distance_to_data});
  attributes.colors.resize(result.calibrated.num_vertices(), 3);
  const double hi = 0.02 * input.model_height;
  for (int v = 0; v < result.calibrated.num_vertices(); ++v) {
    attributes.colors.row(v) = HeatmapColor(std::min(result.distance_to_data[v], hi), 0.0, hi);
  }
  WritePlyWithAttributes(dir / "distance.ply", result.calibrated, attributes);

  Json views = Json::array();
  for (const auto& r : result.reprojection) {
    views.push_back({{"name", r.name},
                     {"landmarks", r.num_landmarks},
                     {"rms_px", r.rms_px},
                     {"max_px", r.max_px},
                     {"rigid_rms_px", r.rigid_rms_px}});
  }
  WriteJsonFile(dir / "reprojection.json", Json{{"views", views}});
  AlignmentFile alignment;
  alignment.world_from_model = result.world_from_model;
  alignment.model_units = frame.units;
  alignment.world_units = input.metric ? "mm" : "arbitrary";
  alignment.warnings = result.warnings;
  alignment.diagnostics = result.diagnostics;
  WriteAlignmentFile(dir / "alignment.json", alignment);

  // Overlays of C on every registered photo.
  const Vertices world = result.world_from_model.Apply(result.calibrated.vertices);
  std::vector<std::optional<Eigen::Vector3d>> model_landmarks(kNumIbugLandmarks);
  for (const auto& b : input.landmark_map.bindings) {
    if (b.ibug_index < 1 || b.ibug_index > kNumIbugLandmarks) continue;
    model_landmarks[b.ibug_index - 1] =
        input.landmark_map.Position(b, world, result.calibrated.faces);
  }
  // Every overlay is drawn again: none of an earlier run (a view no longer
  // registered, the PNGs of older versions) may stay beside them.
  std::filesystem::remove_all(dir / "overlays");
  std::filesystem::create_directories(dir / "overlays");
  // Decoding, drawing and encoding dominate the stage after the solve.
  // The photos as every stage saw them (upright copies where turned).
  const ImageSet images = ReadImageSet(context.UpstreamOutput("ingest", "images.json"));
  std::vector<char> written(input.views.size(), 0);
  ParallelFor(static_cast<int>(input.views.size()), 0, [&](int v) {
    const CalibrationView& view = input.views[v];
    if (!view.registered) return;
    const PhotoInfo* info = images.Find(view.name);
    if (info == nullptr) return;
    const std::filesystem::path& photo = info->path;
    const std::filesystem::path out =
        dir / "overlays" / (std::filesystem::path(view.name).stem().string() + ".jpg");
    WriteOverlay(photo, out, view, world, result.calibrated.faces, model_landmarks);
    written[v] = std::filesystem::exists(out) ? 1 : 0;
  });
  const int overlays = static_cast<int>(std::count(written.begin(), written.end(), 1));

  double worst_rms = 0, mean_rms = 0;
  for (const auto& r : result.reprojection) {
    worst_rms = std::max(worst_rms, r.rms_px);
    mean_rms += r.rms_px / std::max<size_t>(1, result.reprojection.size());
  }
  const Json& d = result.diagnostics;
  context.summary = {{"scale", result.world_from_model.scale},
                     {"metric", input.metric},
                     {"points_used", d["icp"]["points_used"]},
                     {"surface_rms_rigid_rel_height", d["surface_rms_rigid_rel_height"]},
                     {"surface_rms_calibrated_rel_height", d["surface_rms_calibrated_rel_height"]},
                     {"reprojection_rms_px_mean", mean_rms},
                     {"reprojection_rms_px_worst", worst_rms},
                     {"overlays", overlays},
                     {"warnings", result.warnings},
                     {"seconds", d["seconds"]}};
}

}  // namespace headfit
