#include "pipeline/landmark_binding.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <optional>

#include "calibration/landmark_detector.h"
#include "calibration/rigid_alignment.h"
#include "core/error.h"
#include "core/log.h"
#include "core/statistics.h"
#include "models/landmarks_io.h"
#include "render/appearance.h"
#include "render/camera.h"
#include "render/image_codec.h"
#include "render/rasterizer.h"
#include "render/renderer.h"

namespace headfit {

namespace {

constexpr double kPi = 3.14159265358979323846;
// iBUG outer eye corners (1-based), the scale of every agreement figure.
constexpr int kRightEyeOuter = 37;
constexpr int kLeftEyeOuter = 46;

bool IsJaw(int ibug) { return ibug >= 1 && ibug <= 17; }

cv::Mat BgrFromImage(const Image& image) {
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const uint8_t* rgb = image.At(x, y);
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(rgb[2], rgb[1], rgb[0]);
    }
  }
  return bgr;
}

// The head surface point under a detected pixel: the pixel itself when the
// head covers it, else the nearest covered pixel within `radius` (points on
// the outline, such as the jaw, often fall just outside the silhouette).
std::optional<Eigen::Vector3d> SurfaceUnderPixel(const RasterBuffers& buffers, const Mesh& head,
                                                 const Eigen::Vector2d& pixel, int radius) {
  const int px = static_cast<int>(std::lround(pixel.x()));
  const int py = static_cast<int>(std::lround(pixel.y()));
  int best_x = -1, best_y = -1;
  double best = std::numeric_limits<double>::infinity();
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      const int x = px + dx, y = py + dy;
      if (x < 0 || y < 0 || x >= buffers.width || y >= buffers.height) continue;
      if (!buffers.Covered(x, y)) continue;
      const double d = dx * dx + dy * dy;
      if (d < best) {
        best = d;
        best_x = x;
        best_y = y;
      }
    }
  }
  if (best_x < 0) return std::nullopt;
  return InterpolateAt(buffers, head.faces, head.vertices, best_x, best_y);
}

Eigen::Vector3d MedianPoint(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d median;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> values;
    for (const auto& p : points) values.push_back(p[c]);
    median[c] = *UpperMedian(std::move(values));  // points is never empty here
  }
  return median;
}

struct ViewPoints {
  std::string name;
  bool frontal = false;  // within jaw_max_angle_deg of the face direction
  // Per iBUG index - 1: the surface point the detector's pixel lands on.
  std::vector<std::optional<Eigen::Vector3d>> points;
  PinholeCamera camera;
  ImageLandmarks found;
};

}  // namespace

void LandmarkBindingOptions::Check() const {
  if (yaw_deg.empty() || pitch_deg.empty()) {
    throw InputError("landmark binding: yaw_deg and pitch_deg need at least one angle");
  }
  for (double a : yaw_deg) {
    if (!(std::abs(a) < 80.0)) throw InputError("landmark binding: yaw angles must be within 80");
  }
  for (double a : pitch_deg) {
    if (!(std::abs(a) < 60.0)) throw InputError("landmark binding: pitch angles must be within 60");
  }
  if (image_size < 128 || image_size > 4096) {
    throw InputError("landmark binding: image_size must be in [128, 4096]");
  }
  if (!(fill > 0.1 && fill <= 1.0)) throw InputError("landmark binding: fill must be in (0.1, 1]");
  if (!(max_disagreement > 0.0)) {
    throw InputError("landmark binding: max_disagreement must be positive");
  }
  if (!(jaw_max_angle_deg >= 0.0)) {
    throw InputError("landmark binding: jaw_max_angle_deg must be >= 0");
  }
}

bool IsMirrorSymmetric(const Vertices& vertices, const Eigen::Vector3d& lateral) {
  if (vertices.rows() < 3) return false;
  const Eigen::Vector3d n = lateral.normalized();
  const Eigen::Vector3d centre = vertices.colwise().mean().transpose();
  Eigen::Matrix3Xd points = vertices.transpose();
  Eigen::Matrix3Xd mirrored = points;
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = points.col(i);
    mirrored.col(i) = p - 2.0 * n.dot(p - centre) * n;
  }
  const double extent = (points.rowwise().maxCoeff() - points.rowwise().minCoeff()).norm();
  const PointIndex index(points);
  std::vector<double> gaps;
  std::vector<int> nearest;
  std::vector<double> squared;
  for (int i = 0; i < mirrored.cols(); ++i) {
    index.Nearest(mirrored.col(i), 1, &nearest, &squared);
    gaps.push_back(std::sqrt(squared[0]));
  }
  // A few asymmetric details (a seam, an ear's vertex order) are allowed;
  // a real asymmetry (a parted hair mesh, a turned head) moves many points.
  std::sort(gaps.begin(), gaps.end());
  const double p90 = gaps[static_cast<size_t>(0.9 * (gaps.size() - 1))];
  return p90 < 0.005 * extent;
}

LandmarkBindingResult BindLandmarksByDetection(const HeadModel& model,
                                               const LandmarksOptions& detector_options,
                                               const LandmarkBindingOptions& options) {
  options.Check();
  const Eigen::VectorXd neutral = model.NeutralAlpha();
  const Mesh head = model.EvaluateMesh(neutral);
  const ModelFrame& frame = model.Frame();
  const Eigen::Vector3d up = frame.up.normalized();
  const Eigen::Vector3d forward = (frame.forward - frame.forward.dot(up) * up).normalized();
  const Eigen::Vector3d lateral = up.cross(forward).normalized();
  const Eigen::Vector3d lo = head.vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = head.vertices.colwise().maxCoeff().transpose();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const Eigen::VectorXd along_up = head.vertices * up;
  const double height = along_up.maxCoeff() - along_up.minCoeff();

  // The skin alone: headfit's synthetic skin paints eyes, brows and lips
  // where the model's own landmarks are, which would make the detector find
  // that map again (and a model without one would render without them).
  const HeadAppearance appearance(head.vertices, head.faces, LandmarkMap{}, frame,
                                  AppearanceOptions{});
  const std::vector<RenderPart> parts = model.RenderParts(neutral);
  FaceLandmarkDetector detector(detector_options);
  RenderOptions render;
  const double focal = 1.5 * options.image_size;  // a normal lens: little perspective
  const double distance = focal * height / (options.fill * options.image_size);
  // dlib puts the jaw's points on renders up to ~4 % of the image outside
  // the silhouette; they bind to the nearest outline point.
  const int search_radius = std::max(2, options.image_size / 20);

  LandmarkBindingResult result;
  std::vector<ViewPoints> views;
  const int num_views = static_cast<int>(options.yaw_deg.size() * options.pitch_deg.size());
  Progress progress("binding landmarks: rendering and detecting", num_views);
  int view_index = 0;
  for (double pitch : options.pitch_deg) {
    for (double yaw : options.yaw_deg) {
      const double y = yaw * kPi / 180.0, p = pitch * kPi / 180.0;
      const Eigen::Vector3d direction =
          std::cos(p) * (std::cos(y) * forward + std::sin(y) * lateral) + std::sin(p) * up;
      PinholeCamera camera;
      camera.width = camera.height = options.image_size;
      camera.fx = camera.fy = focal;
      camera.cx = camera.cy = 0.5 * (options.image_size - 1);
      camera.camera_from_world = LookAt(centre + distance * direction, centre, up);
      const RenderResult rendered = RenderHead(camera, head.vertices, head.faces, appearance, frame,
                                               render, view_index++, parts);
      // The head alone, front faces only: a landmark on an eyeball binds to
      // the lids around it, not to the inside of the skull behind the
      // eye's opening.
      RasterOptions raster;
      raster.cull_back_faces = true;
      const RasterBuffers head_only = Rasterize(camera, head.vertices, head.faces, raster);
      ViewPoints view;
      char name[64];
      std::snprintf(name, sizeof(name), "yaw%+.0f_pitch%+.0f", yaw, pitch);
      view.name = name;
      view.frontal = std::abs(yaw) <= options.jaw_max_angle_deg &&
                     std::abs(pitch) <= options.jaw_max_angle_deg;
      view.points.resize(kNumLandmarks);
      cv::Mat bgr = BgrFromImage(rendered.image);
      const ImageLandmarks found = detector.Detect(bgr);
      if (!options.overlay_dir.empty()) {
        std::filesystem::create_directories(options.overlay_dir);
        DrawLandmarksOverlay(bgr, found, detector_options.overlay_point_radius);
        WriteImageAtomic(options.overlay_dir / (view.name + ".png"), bgr);
      }
      result.views.push_back(view.name);
      if (found.Empty()) {
        result.views_without_face.push_back(view.name);
      } else {
        for (int k = 0; k < kNumLandmarks; ++k) {
          if (!found.points[k]) continue;
          view.points[k] = SurfaceUnderPixel(head_only, head, found.points[k]->xy, search_radius);
        }
      }
      view.camera = camera;
      view.found = found;
      views.push_back(std::move(view));
      progress.Step();
    }
  }
  const int with_face = num_views - static_cast<int>(result.views_without_face.size());
  if (with_face < std::max(1, (num_views + 1) / 2)) {
    std::string names;
    for (const auto& n : result.views_without_face) names += (names.empty() ? "" : ", ") + n;
    throw StageError("binding landmarks to " + model.Name() + ": the detector found a face in " +
                     std::to_string(with_face) + " of " + std::to_string(num_views) +
                     " renders of the neutral head (none in " + names +
                     "); bind them by hand (a landmarks.json beside the model)");
  }

  // Per landmark: the median over the views, the views near it, their mean.
  std::vector<std::optional<Eigen::Vector3d>> combined(kNumLandmarks);
  std::vector<std::vector<Eigen::Vector3d>> candidates(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    const bool jaw = IsJaw(k + 1);
    for (const ViewPoints& view : views) {
      if (jaw && !view.frontal) continue;
      if (view.points[k]) candidates[k].push_back(*view.points[k]);
    }
    if (!candidates[k].empty()) combined[k] = MedianPoint(candidates[k]);
  }
  if (!combined[kRightEyeOuter - 1] || !combined[kLeftEyeOuter - 1]) {
    throw StageError("binding landmarks to " + model.Name() +
                     ": the outer eye corners were not found in any render");
  }
  const double eye_distance = (*combined[kRightEyeOuter - 1] - *combined[kLeftEyeOuter - 1]).norm();
  const double threshold = options.max_disagreement * eye_distance;
  result.landmarks.resize(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    BoundLandmarkReport& report = result.landmarks[k];
    report.ibug = k + 1;
    report.num_detected = static_cast<int>(candidates[k].size());
    if (!combined[k]) continue;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> kept;
    for (const auto& p : candidates[k]) {
      if ((p - *combined[k]).norm() <= threshold) kept.push_back(p);
    }
    if (kept.empty()) kept.push_back(*combined[k]);
    for (const auto& p : kept) sum += p;
    const Eigen::Vector3d mean = sum / static_cast<double>(kept.size());
    double squared = 0;
    for (const auto& p : kept) squared += (p - mean).squaredNorm();
    report.num_views = static_cast<int>(kept.size());
    report.spread = std::sqrt(squared / kept.size()) / eye_distance;
    combined[k] = mean;
  }

  // Symmetry: a landmark and its mirror partner share one binding, mirrored.
  result.symmetric = options.symmetric && IsMirrorSymmetric(head.vertices, lateral);
  if (result.symmetric) {
    const Eigen::Vector3d mid = head.vertices.colwise().mean().transpose();
    auto mirror = [&](const Eigen::Vector3d& p) {
      return Eigen::Vector3d(p - 2.0 * lateral.dot(p - mid) * lateral);
    };
    std::vector<std::optional<Eigen::Vector3d>> symmetric(kNumLandmarks);
    for (int k = 0; k < kNumLandmarks; ++k) {
      const int partner = IbugMirror(k + 1) - 1;
      if (combined[k] && combined[partner]) {
        const Eigen::Vector3d mirrored = mirror(*combined[partner]);
        result.landmarks[k].mirror_gap = (*combined[k] - mirrored).norm() / eye_distance;
        symmetric[k] = 0.5 * (*combined[k] + mirrored);
      } else if (combined[k]) {
        symmetric[k] = combined[k];
      } else if (combined[partner]) {
        symmetric[k] = mirror(*combined[partner]);
      }
    }
    combined = symmetric;
  }

  const SurfaceQuery surface(head.vertices, head.faces);
  for (int k = 0; k < kNumLandmarks; ++k) {
    if (!combined[k]) continue;
    const SurfacePoint point = surface.Closest(*combined[k]);
    if (point.face < 0) continue;
    LandmarkBinding binding;
    binding.ibug_index = k + 1;
    binding.face = point.face;
    binding.barycentric = point.barycentric;
    result.map.bindings.push_back(binding);
    result.landmarks[k].bound = true;
  }
  const auto position = [&](int ibug) -> std::optional<Eigen::Vector3d> {
    for (const auto& b : result.map.bindings) {
      if (b.ibug_index == ibug) return result.map.Position(b, head.vertices, head.faces);
    }
    return std::nullopt;
  };
  const auto right = position(kRightEyeOuter), left = position(kLeftEyeOuter);
  result.eye_distance = right && left ? (*right - *left).norm() : eye_distance;
  // The check of the whole: the bound inner points (iBUG 18-68) projected
  // back into each render against the detector's points there.
  for (const ViewPoints& view : views) {
    std::vector<double> errors;
    for (int ibug = 18; ibug <= kNumLandmarks; ++ibug) {
      const auto p = position(ibug);
      if (!p || !view.found.points[ibug - 1]) continue;
      const Eigen::Vector3d c = view.camera.ToCamera(*p);
      if (c.z() <= 0) continue;
      errors.push_back((view.camera.ProjectCamera(c) - view.found.points[ibug - 1]->xy).norm());
    }
    if (errors.empty()) continue;
    std::sort(errors.begin(), errors.end());
    result.inner_reprojection_px[view.name] = errors[errors.size() / 2];
  }
  return result;
}

nlohmann::json LandmarkBindingResult::ToJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& l : landmarks) {
    list.push_back({{"ibug", l.ibug},
                    {"bound", l.bound},
                    {"num_views", l.num_views},
                    {"num_detected", l.num_detected},
                    {"spread_rel_eye_distance", l.spread},
                    {"mirror_gap_rel_eye_distance", l.mirror_gap}});
  }
  return {{"format", "headfit-landmark-binding-report/1"},
          {"method", "detector on renders of the neutral head"},
          {"views", views},
          {"views_without_face", views_without_face},
          {"symmetric", symmetric},
          {"eye_distance_model_units", eye_distance},
          {"inner_reprojection_median_px", inner_reprojection_px},
          {"landmarks", list}};
}

}  // namespace headfit
