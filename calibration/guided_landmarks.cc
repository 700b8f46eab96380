#include "calibration/guided_landmarks.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "calibration/landmark_detector.h"
#include "core/config.h"
#include "core/error.h"
#include "core/log.h"
#include "core/statistics.h"
#include "render/image_codec.h"

namespace headfit {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Points the predictor finds again in a box the geometry predicted: less
// sure than a frontal detection, surer than a profile cascade's (0.4).
constexpr double kGuidedConfidence = 0.8;
// dlib's frontal detector finds faces from about 80 px; a predicted box far
// below that is a degenerate projection.
constexpr double kMinFaceBoxPx = 16.0;

struct Box {
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
  double Side() const { return std::max(max_x - min_x, max_y - min_y); }
  Eigen::Vector2d Centre() const { return {0.5 * (min_x + max_x), 0.5 * (min_y + max_y)}; }
};

template <typename Points, typename Get>
std::optional<Box> BoundingBox(const Points& points, Get get) {
  std::optional<Box> box;
  for (const auto& p : points) {
    const std::optional<Eigen::Vector2d> xy = get(p);
    if (!xy) continue;
    if (!box) box = Box{xy->x(), xy->y(), xy->x(), xy->y()};
    box->min_x = std::min(box->min_x, xy->x());
    box->min_y = std::min(box->min_y, xy->y());
    box->max_x = std::max(box->max_x, xy->x());
    box->max_y = std::max(box->max_y, xy->y());
  }
  return box;
}

// The median point-to-projection distance over the points both have.
std::optional<double> MedianDistance(const ImageLandmarks& found,
                                     const std::vector<std::optional<Eigen::Vector2d>>& projected) {
  std::vector<double> distances;
  for (int k = 0; k < kNumLandmarks; ++k) {
    if (found.points[k] && projected[k]) {
      distances.push_back((found.points[k]->xy - *projected[k]).norm());
    }
  }
  return UpperMedian(std::move(distances));
}

// No landmark, but the photo's backend and head mask as they were.
ImageLandmarks WithoutPoints(const ImageLandmarks& found) {
  ImageLandmarks empty;
  empty.backend = found.backend;
  empty.silhouette = found.silhouette;
  return empty;
}

bool IsDetectorView(const ImageLandmarks& found) {
  return found.backend == "dlib" || found.backend == "auto";
}

}  // namespace

const OptionSchema<GuidedLandmarksOptions>& GuidedLandmarksOptions::Schema() {
  using O = GuidedLandmarksOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("reconstruct")
          .Flag("guided_landmarks", &O::enabled,
                "After the first SfM, detect the landmarks again inside the face box the "
                "triangulated landmarks predict, keep only points near their projection, and "
                "triangulate again. Off: the detector's landmarks as found.")
          .Number("guided_max_view_disagreement", &O::max_view_disagreement, Range::Above(0),
                  "A view's find disagrees with the geometry when its points' median distance "
                  "to the projections exceeds this fraction of the face's size.")
          .Number("guided_max_point_disagreement", &O::max_point_disagreement, Range::Above(0),
                  "A point further than this fraction of the face's size from its projection "
                  "is dropped.")
          .Number("guided_min_projected", &O::min_projected, Range::Closed(3, kNumLandmarks),
                  "Projected landmarks a view needs before a face box is predicted in it.")
          .Number("guided_max_jaw_view_angle_deg", &O::max_jaw_view_angle_deg,
                  Range::LeftOpen(0, 180),
                  "A jaw point seen at more than this angle from its outward direction is "
                  "hidden behind the turned head (the outline points face sideways: about 90 "
                  "from the front).");
  return schema;
}

GuidedLandmarksOptions GuidedLandmarksOptions::FromConfig(const Config& config) {
  return ReadOptions<GuidedLandmarksOptions>(config);
}

void GuidedLandmarksOptions::Check() const { Schema().CheckValues(*this); }

std::array<bool, 17> HiddenJawPoints(const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
                                     const Eigen::Vector3d& camera_centre,
                                     double max_view_angle_deg) {
  std::array<bool, 17> hidden{};
  const auto& right_eye = landmarks3d[36];  // iBUG 37, the subject's right outer corner
  const auto& left_eye = landmarks3d[45];   // iBUG 46
  const auto& chin = landmarks3d[8];        // iBUG 9
  const auto& nose_tip = landmarks3d[30];   // iBUG 31
  if (!right_eye || !left_eye || !chin || !nose_tip) return hidden;
  const Eigen::Vector3d to_left = (*left_eye - *right_eye).normalized();
  const Eigen::Vector3d eyes = 0.5 * (*right_eye + *left_eye);
  Eigen::Vector3d forward = to_left.cross(*chin - eyes);
  if (forward.norm() < 1e-12) return hidden;
  forward.normalize();
  // The nose stands out of the face: forward is the side it is on.
  if (forward.dot(*nose_tip - 0.5 * (eyes + *chin)) < 0) forward = -forward;
  const double cos_limit = std::cos(max_view_angle_deg * kPi / 180.0);
  for (int k = 0; k < 17; ++k) {
    if (!landmarks3d[k]) continue;
    // The outline turns from the right ear (iBUG 1) past the chin (9) to
    // the left ear (17): its outward direction turns from right to left.
    const double angle = (k - 8) / 8.0 * 0.5 * kPi;
    const Eigen::Vector3d outward = std::cos(angle) * forward + std::sin(angle) * to_left;
    const Eigen::Vector3d to_camera = (camera_centre - *landmarks3d[k]).normalized();
    hidden[k] = outward.dot(to_camera) < cos_limit;
  }
  return hidden;
}

std::array<double, 4> PredictFaceBox(const std::vector<std::optional<Eigen::Vector2d>>& projected,
                                     const std::map<std::string, ImageLandmarks>& detected) {
  const auto box = BoundingBox(projected, [](const auto& p) { return p; });
  if (!box) return {0, 0, 0, 0};
  // The frontal detector's box against its own points' box, per view.
  std::vector<double> dx, dy, size;
  for (const auto& [name, found] : detected) {
    if (found.detector != "frontal" || !found.face_box || found.NumFound() < kNumLandmarks) {
      continue;
    }
    const auto points = BoundingBox(found.points, [](const auto& p) {
      return p ? std::optional<Eigen::Vector2d>(p->xy) : std::nullopt;
    });
    const auto& b = *found.face_box;
    const double side = points->Side();
    if (side <= 0) continue;
    dx.push_back((b[0] + 0.5 * b[2] - points->Centre().x()) / side);
    dy.push_back((b[1] + 0.5 * b[3] - points->Centre().y()) / side);
    size.push_back(0.5 * (b[2] + b[3]) / side);
  }
  // dlib's frontal box on rendered heads: a little above the points' centre
  // (it spans brows to chin, the points reach below), a tenth larger.
  const double offset_x = UpperMedian(dx).value_or(0.0);
  const double offset_y = UpperMedian(dy).value_or(-0.1);
  const double scale = UpperMedian(size).value_or(1.09);
  const double side = scale * box->Side();
  const Eigen::Vector2d centre = box->Centre() + box->Side() * Eigen::Vector2d(offset_x, offset_y);
  return {centre.x() - 0.5 * side, centre.y() - 0.5 * side, side, side};
}

std::vector<GuidedViewReport> GuideLandmarks(
    const ImageSet& images, const std::vector<GuidedView>& views,
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
    const LandmarksOptions& detector_options, const GuidedLandmarksOptions& options,
    std::map<std::string, ImageLandmarks>* landmarks, const std::filesystem::path& overlay_dir) {
  options.Check();
  if (!overlay_dir.empty()) {
    std::filesystem::remove_all(overlay_dir);  // none of an earlier run may stay
    std::filesystem::create_directories(overlay_dir);
  }
  const std::map<std::string, ImageLandmarks> detected = *landmarks;
  std::unique_ptr<FaceLandmarkDetector> detector;
  std::vector<GuidedViewReport> reports;
  for (const GuidedView& view : views) {
    auto it = landmarks->find(view.camera_name);
    if (it == landmarks->end() || !IsDetectorView(it->second)) continue;
    ImageLandmarks& found = it->second;
    GuidedViewReport report;
    report.name = view.camera_name;
    report.detector = found.detector;
    report.points_before = found.NumFound();

    const Eigen::Matrix3d rotation = view.camera_from_world.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = view.camera_from_world.topRightCorner<3, 1>();
    std::vector<std::optional<Eigen::Vector2d>> projected(kNumLandmarks);
    int num_projected = 0;
    for (int k = 0; k < kNumLandmarks; ++k) {
      if (!landmarks3d[k]) continue;
      const Eigen::Vector3d p = rotation * *landmarks3d[k] + translation;
      if (p.z() <= 0) continue;
      const Eigen::Vector2d pixel = view.intrinsics.Project(p);
      // A landmark far outside the photo is a bad triangulation, not a face
      // cut by the frame; it would blow up the face's box.
      const double margin_x = 0.25 * view.intrinsics.width;
      const double margin_y = 0.25 * view.intrinsics.height;
      if (pixel.x() < -margin_x || pixel.y() < -margin_y ||
          pixel.x() > view.intrinsics.width + margin_x ||
          pixel.y() > view.intrinsics.height + margin_y) {
        continue;
      }
      projected[k] = pixel;
      ++num_projected;
    }
    const bool guessed = found.detector == "neighbours";
    if (num_projected < options.min_projected) {
      // No geometry to check against: a guess is not used, a find is.
      report.action = "skipped";
      if (guessed) found = WithoutPoints(found);
      report.points_after = found.NumFound();
      reports.push_back(report);
      continue;
    }
    const auto box = BoundingBox(projected, [](const auto& p) { return p; });
    const double face_size = std::max(1.0, box->Side());
    const auto before = MedianDistance(found, projected);
    report.disagreement = before ? *before / face_size : -1.0;

    const bool trusted_find = !found.Empty() && found.detector == "frontal" && before &&
                              *before <= options.max_view_disagreement * face_size;
    if (trusted_find) {
      // A find that agrees is used as found: the scatter of its points is
      // the detector's noise, which calibrate and the fit measure to decide
      // how far to trust the landmarks; pruning it here would hide it.
      report.action = "kept";
      report.points_after = found.NumFound();
      report.disagreement_after = report.disagreement;
      reports.push_back(report);
      continue;
    }
    ImageLandmarks chosen = found;
    cv::Mat photo_pixels;
    const std::array<double, 4> predicted_box = PredictFaceBox(projected, detected);
    const PhotoInfo* photo = images.Find(view.camera_name);
    // A face a few pixels across (landmarks projecting onto one spot) has
    // nothing for the predictor to find.
    ImageLandmarks again;
    if (photo != nullptr && predicted_box[2] >= kMinFaceBoxPx) {
      if (!detector) detector = std::make_unique<FaceLandmarkDetector>(detector_options);
      photo_pixels = ReadBgrImage(photo->path);
      again = detector->DetectInBox(photo_pixels, predicted_box, kGuidedConfidence, "guided");
    }
    again.backend = found.backend;
    const auto redetected = MedianDistance(again, projected);
    // The old detection stays only when it was a real find and agrees better.
    if (redetected && (guessed || found.Empty() || !before || *redetected <= *before)) {
      chosen = std::move(again);
      report.action = "redetected";
    } else {
      report.action = guessed || found.Empty() ? "dropped" : "kept";
      if (guessed) chosen = WithoutPoints(found);
    }

    // Every point of a re-detection or a doubtful find is checked against
    // the geometry; hidden jaw points go.
    const int chosen_before = chosen.NumFound();
    const Eigen::Vector3d centre = -rotation.transpose() * translation;
    const std::array<bool, 17> hidden =
        HiddenJawPoints(landmarks3d, centre, options.max_jaw_view_angle_deg);
    for (int k = 0; k < kNumLandmarks; ++k) {
      if (!chosen.points[k]) continue;
      if (k < 17 && hidden[k]) {
        chosen.points[k].reset();
        ++report.hidden_dropped;
      } else if (projected[k] && (chosen.points[k]->xy - *projected[k]).norm() >
                                     options.max_point_disagreement * face_size) {
        chosen.points[k].reset();
        ++report.unsupported_dropped;
      } else if (!projected[k] && report.action == "redetected") {
        // A re-detected point that no 3D landmark checks is a guess.
        chosen.points[k].reset();
        ++report.unsupported_dropped;
      }
    }
    // A guess, a doubtful find or a re-detection of which most points
    // disagree is wrong as a whole (the frontal predictor on a profile): its
    // few agreeing points agree by chance.
    if (chosen.NumFound() * 2 < chosen_before) {
      chosen = WithoutPoints(found);
      report.action = "dropped";
    }
    if (chosen.Empty() && report.action != "kept") report.action = "dropped";
    const auto after = MedianDistance(chosen, projected);
    report.disagreement_after = after ? *after / face_size : -1.0;
    report.points_after = chosen.NumFound();
    chosen.silhouette = found.silhouette;
    if (!overlay_dir.empty() && !photo_pixels.empty()) {
      cv::Mat overlay = photo_pixels.clone();
      ImageLandmarks drawn = chosen;
      drawn.face_box = predicted_box;
      const int radius = std::max(2, static_cast<int>(face_size / 120));
      for (const auto& p : projected) {
        if (p) {
          cv::circle(overlay, cv::Point(std::lround(p->x()), std::lround(p->y())), radius,
                     cv::Scalar(255, 80, 0), std::max(1, radius / 2), cv::LINE_AA);
        }
      }
      DrawLandmarksOverlay(overlay, drawn, detector_options.overlay_point_radius);
      WriteImageAtomic(
          overlay_dir / (std::filesystem::path(view.camera_name).stem().string() + ".jpg"),
          overlay);
    }
    found = std::move(chosen);
    reports.push_back(report);
  }
  return reports;
}

nlohmann::json GuidedReportsToJson(const std::vector<GuidedViewReport>& reports) {
  nlohmann::json views = nlohmann::json::object();
  for (const auto& r : reports) {
    views[r.name] = {
        {"action", r.action},
        {"detector", r.detector},
        {"disagreement", r.disagreement < 0 ? nlohmann::json() : nlohmann::json(r.disagreement)},
        {"disagreement_after",
         r.disagreement_after < 0 ? nlohmann::json() : nlohmann::json(r.disagreement_after)},
        {"points_before", r.points_before},
        {"points_after", r.points_after},
        {"hidden_jaw_points_dropped", r.hidden_dropped},
        {"unsupported_points_dropped", r.unsupported_dropped}};
  }
  return views;
}

}  // namespace headfit
