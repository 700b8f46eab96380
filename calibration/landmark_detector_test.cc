#include "calibration/landmark_detector.h"

#include <gtest/gtest.h>

#include <chrono>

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

}  // namespace
}  // namespace headfit
