#include "calibration/landmark_detector.h"

#include <gtest/gtest.h>

#include <chrono>
#include <limits>

#include "calibration/guided_landmarks.h"
#include "calibration/image_set.h"
#include "calibration/landmark_finder.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "render/image_codec.h"

namespace headfit {
namespace {

// Issue 6: mean error over the outer-eye-corner distance below 0.05.
constexpr double kMaxNormalizedError = 0.05;

TEST(LandmarkDetectorTest, DlibMatchesTheAnnotatedPhoto) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.ppm");
  const auto dir = testing::SharedDataDir() / "faces";
  const cv::Mat photo = ReadBgrImage(dir / "takeo.ppm");
  const ImageLandmarks reference = ReadPtsFile(dir / "takeo.pts");
  FaceLandmarkDetector detector{LandmarksOptions{}};
  const auto start = std::chrono::steady_clock::now();
  const ImageLandmarks found = detector.Detect(photo);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(found.NumFound(), kNumLandmarks);
  EXPECT_EQ(found.detector, "frontal");
  const double error = NormalizedMeanError(found, reference);
  RecordProperty("normalized_mean_error", std::to_string(error));
  RecordProperty("detect_seconds", std::to_string(seconds));
  std::printf("takeo: normalised mean error %.4f, detection %.3f s\n", error, seconds);
  EXPECT_LT(error, kMaxNormalizedError);
  ASSERT_TRUE(found.face_box.has_value());
}

TEST(LandmarkDetectorTest, NoFaceInNoise) {
  cv::Mat noise(300, 300, CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
  LandmarksOptions options;
  options.profile_fallback = true;
  FaceLandmarkDetector detector{options};
  EXPECT_TRUE(detector.Detect(noise).Empty());
}

TEST(LandmarkDetectorTest, MissingModelIsAClearError) {
  LandmarksOptions options;
  options.dlib_model = "/nonexistent/shape_predictor.dat";
  try {
    FaceLandmarkDetector detector{options};
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("libdlib-data"), std::string::npos);
  }
}

ImageSet OnePhoto(const std::filesystem::path& path, int width, int height) {
  ImageSet set;
  set.photos_dir = path.parent_path();
  set.image_dir = set.photos_dir;
  PhotoInfo photo;
  photo.name = path.filename().string();
  photo.path = path;
  photo.source_path = path;
  photo.width = width;
  photo.height = height;
  set.images.push_back(photo);
  return set;
}

TEST(FindLandmarksTest, AutoUsesAnnotationDlibDetects) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.ppm");
  const auto photo = testing::SharedDataDir() / "faces" / "takeo.ppm";
  const ImageSet set = OnePhoto(photo, 150, 225);
  const auto out = testing::MakeTempDir("find-landmarks");
  std::vector<std::filesystem::path> inputs;
  LandmarksOptions options;
  // An overlay of an earlier run (older versions wrote PNGs) does not stay.
  std::filesystem::create_directories(out / "auto" / "overlays");
  WriteFileAtomic(out / "auto" / "overlays" / "takeo.png", "stale");
  Json summary = FindLandmarks(set, options, out / "auto", &inputs);
  EXPECT_EQ(summary["num_with_face"], 1);
  EXPECT_FALSE(std::filesystem::exists(out / "auto" / "overlays" / "takeo.png"));
  auto result = ReadLandmarksFile(out / "auto" / "landmarks.json");
  EXPECT_EQ(result.at("takeo.ppm").backend, "file");  // takeo.pts lies beside it
  EXPECT_TRUE(std::filesystem::exists(out / "auto" / "overlays" / "takeo.jpg"));
  ASSERT_EQ(inputs.size(), 1u);

  options.backend = "dlib";
  FindLandmarks(set, options, out / "dlib", &inputs);
  result = ReadLandmarksFile(out / "dlib" / "landmarks.json");
  EXPECT_EQ(result.at("takeo.ppm").backend, "dlib");
  EXPECT_LT(
      NormalizedMeanError(result.at("takeo.ppm"), ReadPtsFile(photo.parent_path() / "takeo.pts")),
      kMaxNormalizedError);

  options.backend = "truth";
  EXPECT_THROW(FindLandmarks(set, options, out / "truth", &inputs), InputError);
}

TEST(FindLandmarksTest, PhotosWithoutFaceAreNamedInTheError) {
  const auto dir = testing::MakeTempDir("no-face");
  cv::Mat grey(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  WriteImageAtomic(dir / "wall.png", grey);
  LandmarksOptions options;
  options.backend = "dlib";
  std::vector<std::filesystem::path> inputs;
  try {
    FindLandmarks(OnePhoto(dir / "wall.png", 320, 240), options, dir / "out", &inputs);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("wall.png"), std::string::npos) << error.what();
  }
  options.backend = "file";
  EXPECT_THROW(FindLandmarks(OnePhoto(dir / "wall.png", 320, 240), options, dir / "out", &inputs),
               InputError);
}


// Geometry-guided detection on crops of the real annotated photo that cut
// the face at the frame's edge. The geometry is exact here: the annotation
// lifted onto a plane in front of a camera whose projection gives it back,
// as a well-registered view projects its triangulated landmarks.
struct CroppedFace {
  std::filesystem::path photo;
  ImageLandmarks annotation;  // in the crop's pixels
  GuidedView view;
  std::vector<std::optional<Eigen::Vector3d>> landmarks3d;
};

CroppedFace CropTakeo(const cv::Rect& crop, const std::filesystem::path& dir) {
  const auto shared = testing::SharedDataDir() / "faces";
  const cv::Mat photo = ReadBgrImage(shared / "takeo.ppm");
  CroppedFace face;
  face.photo = dir / "crop.png";
  WriteImageAtomic(face.photo, photo(crop).clone());
  const ImageLandmarks full = ReadPtsFile(shared / "takeo.pts");
  face.view.camera_name = "crop.png";
  face.view.intrinsics.width = crop.width;
  face.view.intrinsics.height = crop.height;
  face.view.intrinsics.fx = face.view.intrinsics.fy = 500;
  face.view.intrinsics.cx = face.view.intrinsics.cy = 0;
  face.landmarks3d.resize(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    const Eigen::Vector2d xy = full.points[k]->xy - Eigen::Vector2d(crop.x, crop.y);
    face.annotation.points[k] = Landmark2d{xy, 1.0};
    face.landmarks3d[k] = Eigen::Vector3d(xy.x() / 500.0, xy.y() / 500.0, 1.0);
  }
  return face;
}

// The crop's guided landmarks against dlib alone; fills the errors
// (infinity where no landmarks) and returns the guided result.
ImageLandmarks GuideOnCrop(const cv::Rect& crop, const std::string& label, double* alone_error,
                           double* guided_error, std::string* action,
                           const std::string& found_by = "") {
  const auto dir = testing::MakeTempDir("guided-crop");
  const CroppedFace face = CropTakeo(crop, dir);
  FaceLandmarkDetector detector{LandmarksOptions{}};
  const ImageLandmarks alone = detector.Detect(ReadBgrImage(face.photo));
  *alone_error = alone.Empty() ? std::numeric_limits<double>::infinity()
                               : NormalizedMeanError(alone, face.annotation);
  // As the landmarks stage leaves it: dlib's result, checked by the geometry.
  std::map<std::string, ImageLandmarks> landmarks{{"crop.png", alone}};
  landmarks["crop.png"].backend = "dlib";
  if (!found_by.empty() && !alone.Empty()) landmarks["crop.png"].detector = found_by;
  GuidedLandmarksOptions options;
  options.max_jaw_view_angle_deg = 180;  // a plane has no far side
  const auto reports = GuideLandmarks(OnePhoto(face.photo, crop.width, crop.height), {face.view},
                                      face.landmarks3d, LandmarksOptions{}, options, &landmarks);
  const ImageLandmarks guided = landmarks["crop.png"];
  *action = reports.empty() ? "none" : reports[0].action;
  *guided_error = guided.Empty() ? std::numeric_limits<double>::infinity()
                                 : NormalizedMeanError(guided, face.annotation);
  std::printf("%s: dlib alone %s (error %.4f), guided: %s, %d points, error %.4f\n",
              label.c_str(), alone.Empty() ? "finds no face" : alone.detector.c_str(),
              *alone_error, action->c_str(), guided.NumFound(), *guided_error);
  for (const auto& p : guided.points) {
    if (!p) continue;
    EXPECT_TRUE(p->xy.x() >= 0 && p->xy.y() >= 0 && p->xy.x() < crop.width &&
                p->xy.y() < crop.height)
        << "a kept point outside the photo";
  }
  return guided;
}

TEST(GuidedDetectionTest, FindsAFaceCutAtTheEyes) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.ppm");
  double alone = 0, guided = 0;
  std::string action;
  // From the eyes down: dlib's face detector finds nothing.
  const ImageLandmarks found =
      GuideOnCrop(cv::Rect(0, 100, 150, 100), "cut at the eyes", &alone, &guided, &action);
  EXPECT_EQ(action, "redetected");
  EXPECT_GE(found.NumFound(), 30);
  EXPECT_LT(guided, kMaxNormalizedError);
  EXPECT_LE(guided, alone);
}

TEST(GuidedDetectionTest, CorrectsATightCrop) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.ppm");
  double alone = 0, guided = 0;
  std::string action;
  // Brows, chin and both sides of the jaw cut: dlib finds the face but
  // misplaces its points (0.13 of the eye distance).
  GuideOnCrop(cv::Rect(20, 60, 100, 85), "tight crop", &alone, &guided, &action);
  EXPECT_EQ(action, "redetected");
  EXPECT_LT(guided, 0.06);
  EXPECT_LT(guided, 0.5 * alone);
}

TEST(GuidedDetectionTest, KeepsNoPointOfADoubtfulFindThatDisagrees) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.ppm");
  double alone = 0, guided = 0;
  std::string action;
  // The face's right half outside the photo, found as the profile cascade
  // finds a turned head: not trusted as a whole, checked point by point.
  const cv::Rect crop(75, 40, 75, 150);
  const ImageLandmarks found =
      GuideOnCrop(crop, "half a face, profile", &alone, &guided, &action, "profile");
  // Whatever is kept lies within the gate of the geometry (here the
  // annotation itself), as a fraction of the projected face's size.
  const auto dir = testing::MakeTempDir("guided-crop-check");
  const CroppedFace face = CropTakeo(crop, dir);
  double lo_x = 1e9, hi_x = -1e9, lo_y = 1e9, hi_y = -1e9;
  for (const auto& p : face.annotation.points) {
    lo_x = std::min(lo_x, p->xy.x());
    hi_x = std::max(hi_x, p->xy.x());
    lo_y = std::min(lo_y, p->xy.y());
    hi_y = std::max(hi_y, p->xy.y());
  }
  const double face_size = std::max(hi_x - lo_x, hi_y - lo_y);
  const double gate = GuidedLandmarksOptions{}.max_point_disagreement * face_size;
  for (int k = 0; k < kNumLandmarks; ++k) {
    if (!found.points[k]) continue;
    EXPECT_LE((found.points[k]->xy - face.annotation.points[k]->xy).norm(), gate + 1e-9)
        << "iBUG " << k + 1;
  }
  EXPECT_LT(found.NumFound(), kNumLandmarks);
  if (!found.Empty()) EXPECT_LT(guided, alone);
}

}  // namespace
}  // namespace headfit
