#include "calibration/landmark_finder.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <memory>

#include "calibration/landmark_detector.h"
#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"
#include "core/log.h"
#include "core/parallel.h"
#include "render/image_codec.h"

namespace headfit {

namespace {

// Landmarks found inside a box predicted from neighbouring views are guesses.
constexpr double kNeighbourConfidence = 0.25;

}  // namespace

nlohmann::json FindLandmarks(const ImageSet& images, const LandmarksOptions& options,
                             const std::filesystem::path& out_dir,
                             std::vector<std::filesystem::path>* inputs,
                             const HeadSegmentationOptions& silhouette) {
  const auto start = std::chrono::steady_clock::now();
  std::map<std::string, ImageLandmarks> truth;
  if (options.backend == "truth") {
    const auto truth_path = images.photos_dir / "truth.json";
    if (!std::filesystem::exists(truth_path)) {
      throw InputError(truth_path.string() +
                       ": not found; landmarks.backend 'truth' is for photo folders made by "
                       "`headfit synth`");
    }
    truth = ReadTruthLandmarks(truth_path);
    inputs->push_back(truth_path);
  }
  std::unique_ptr<FaceLandmarkDetector> detector;
  auto get_detector = [&]() -> FaceLandmarkDetector& {
    if (!detector) detector = std::make_unique<FaceLandmarkDetector>(options);
    return *detector;
  };

  const int n = static_cast<int>(images.images.size());
  std::vector<ImageLandmarks> found(n);
  std::vector<cv::Mat> photos(n);
  // Decoding is independent per photo (and most of the time with
  // annotations); the detector below is one shared object, so it runs in order.
  ParallelFor(n, 0, [&](int i) { photos[i] = ReadBgrImage(images.images[i].path); });
  Progress progress("landmarks", n);
  for (int i = 0; i < n; ++i) {
    const PhotoInfo& photo = images.images[i];
    const auto annotation = FindAnnotationFile(photo.source_path);
    if (options.backend == "truth") {
      const auto it = truth.find(photo.name);
      if (it == truth.end()) {
        LogWarning("truth.json has no view '" + photo.name + "'");
      } else {
        found[i] = it->second;
      }
    } else if (options.backend == "file" || (options.backend == "auto" && annotation)) {
      if (!annotation) {
        throw InputError(photo.source_path.string() +
                         ": landmarks.backend is 'file' but there is no " +
                         photo.source_path.stem().string() + ".pts or " +
                         photo.source_path.stem().string() +
                         ".landmarks.json beside it");
      }
      found[i] = ReadAnnotationFile(*annotation);
      inputs->push_back(*annotation);
    } else {
      found[i] = get_detector().Detect(photos[i]);
    }
    progress.Step();
  }

  // Turned heads that no detector finds: the face box of the nearest solved
  // views (in name order, which is capture order for synth and most rigs).
  const bool detecting = options.backend == "dlib" || options.backend == "auto";
  if (detecting && options.neighbour_fallback) {
    for (int i = 0; i < n; ++i) {
      if (!found[i].Empty() || found[i].backend == "file") continue;
      std::vector<std::array<double, 4>> boxes;
      for (int step : {-1, 1}) {
        for (int j = i + step; j >= 0 && j < n; j += step) {
          if (found[j].face_box && found[j].detector != "neighbours") {
            boxes.push_back(*found[j].face_box);
            break;
          }
        }
      }
      if (boxes.empty()) continue;
      std::array<double, 4> box{0, 0, 0, 0};
      for (const auto& b : boxes) {
        for (int k = 0; k < 4; ++k) box[k] += b[k] / boxes.size();
      }
      found[i] = get_detector().DetectInBox(photos[i], box, kNeighbourConfidence);
      LogWarning(images.images[i].name + ": no face detected; landmarks from the face box of " +
                 "the neighbouring views (low confidence)");
    }
  }

  // Every overlay is drawn again: none of an earlier run (a photo since
  // removed, the PNGs of older versions) may stay beside them.
  std::filesystem::remove_all(out_dir / "overlays");
  std::filesystem::create_directories(out_dir / "overlays");
  if (silhouette.enabled) {
    std::filesystem::create_directories(out_dir / "silhouettes");
  } else {
    std::filesystem::remove_all(out_dir / "silhouettes");  // masks of an earlier run
  }
  std::atomic<int> num_silhouettes{0};
  ParallelFor(n, 0, [&](int i) {
    const std::string stem = images.images[i].path.stem().string();
    cv::Mat& overlay = photos[i];
    cv::Mat mask;
    if (silhouette.enabled) {
      // From the clean photo, before the overlay is drawn into it.
      mask = SegmentHead(photos[i], found[i], silhouette);
      const std::filesystem::path relative = std::filesystem::path("silhouettes") / (stem + ".png");
      if (!mask.empty()) {
        WriteImageAtomic(out_dir / relative, mask);
        found[i].silhouette = relative.generic_string();
        ++num_silhouettes;
      } else {
        // No stale mask of an earlier run may stand for this photo.
        std::filesystem::remove(out_dir / relative);
      }
    }
    DrawMaskOutline(overlay, mask, cv::Scalar(0, 230, 255),
                    std::max(1, std::min(overlay.cols, overlay.rows) / 700));
    DrawLandmarksOverlay(overlay, found[i], options.overlay_point_radius);
    WriteImageAtomic(out_dir / "overlays" / (stem + ".jpg"), overlay);
  });
  ImageLandmarksFile file;
  std::vector<std::string> without_face;
  int with_face = 0;
  for (int i = 0; i < n; ++i) {
    const PhotoInfo& photo = images.images[i];
    if (found[i].backend.empty()) found[i].backend = options.backend;
    if (found[i].Empty()) {
      without_face.push_back(photo.name);
    } else {
      ++with_face;
    }
    file.images[photo.name] = {found[i], photo.width, photo.height};
  }
  std::string missing_list;
  for (const auto& name : without_face) missing_list += (missing_list.empty() ? "" : ", ") + name;
  if (with_face < options.min_images_with_face) {
    throw InputError("no face found in " + std::to_string(without_face.size()) + " of " +
                     std::to_string(n) + " photos (" + missing_list +
                     "); try photos with the face larger and well lit, annotations (<photo>.pts "
                     "beside each photo with landmarks.backend file), or a lower "
                     "landmarks.dlib_adjust_threshold");
  }
  if (!without_face.empty()) LogWarning("no face found in: " + missing_list);
  WriteImageLandmarksFile(out_dir / "landmarks.json", file);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  LogInfo("landmarks: " + std::to_string(with_face) + "/" + std::to_string(n) +
          " photos with a face (" + options.backend + ")");
  Json summary{{"backend", options.backend},
               {"num_images", n},
               {"num_with_face", with_face},
               {"images_without_face", without_face},
               {"seconds", seconds}};
  summary["num_silhouettes"] = num_silhouettes.load();
  return summary;
}

}  // namespace headfit
