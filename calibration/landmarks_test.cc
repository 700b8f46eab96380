#include "calibration/landmarks.h"

#include <gtest/gtest.h>

#include <limits>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "models/landmarks_io.h"

namespace headfit {
namespace {

std::string PtsText(int count, int declared) {
  std::string text = "version: 1\nn_points:  " + std::to_string(declared) + "\n{\n";
  for (int i = 0; i < count; ++i) {
    text += std::to_string(10 + i) + ".5 " + std::to_string(100 + 2 * i) + "\n";
  }
  return text + "}\n";
}

TEST(PtsReaderTest, ConvertsOneBasedToZeroBased) {
  const auto dir = testing::MakeTempDir("pts");
  WriteFileAtomic(dir / "a.pts", PtsText(68, 68));
  const ImageLandmarks landmarks = ReadPtsFile(dir / "a.pts");
  ASSERT_EQ(landmarks.NumFound(), kNumLandmarks);
  EXPECT_DOUBLE_EQ(landmarks.points[0]->xy.x(), 9.5);
  EXPECT_DOUBLE_EQ(landmarks.points[0]->xy.y(), 99.0);
  EXPECT_DOUBLE_EQ(landmarks.points[67]->xy.x(), 76.5);
  EXPECT_DOUBLE_EQ(landmarks.points[67]->xy.y(), 233.0);
  EXPECT_EQ(landmarks.backend, "file");
}

TEST(PtsReaderTest, WriteReadRoundTrip) {
  const auto dir = testing::MakeTempDir("pts-roundtrip");
  WriteFileAtomic(dir / "a.pts", PtsText(68, 68));
  const ImageLandmarks original = ReadPtsFile(dir / "a.pts");
  WritePtsFile(dir / "b.pts", original);
  const ImageLandmarks copy = ReadPtsFile(dir / "b.pts");
  for (int i = 0; i < kNumLandmarks; ++i) {
    EXPECT_NEAR((copy.points[i]->xy - original.points[i]->xy).norm(), 0, 1e-9);
  }
}

TEST(PtsReaderTest, ReadsTheSharedPhotoAnnotation) {
  HEADFIT_REQUIRE_SHARED("faces/takeo.pts");
  const ImageLandmarks landmarks = ReadPtsFile(testing::SharedDataDir() / "faces/takeo.pts");
  ASSERT_EQ(landmarks.NumFound(), kNumLandmarks);
  // First point of the file is "32.310345 99.612347" (1-based).
  EXPECT_NEAR(landmarks.points[0]->xy.x(), 31.310345, 1e-9);
  EXPECT_NEAR(landmarks.points[0]->xy.y(), 98.612347, 1e-9);
}

TEST(PtsReaderTest, RejectsMalformedFilesNamingTheLine) {
  const auto dir = testing::MakeTempDir("pts-bad");
  auto expect_error = [&](const std::string& text, const std::string& fragment) {
    WriteFileAtomic(dir / "bad.pts", text);
    try {
      ReadPtsFile(dir / "bad.pts");
      ADD_FAILURE() << "no error for: " << fragment;
    } catch (const InputError& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find("bad.pts"), std::string::npos) << message;
      EXPECT_NE(message.find(fragment), std::string::npos) << message;
    }
  };
  expect_error(PtsText(67, 68), "block has 67");
  expect_error(PtsText(5, 5), "68-point");
  expect_error("version: 1\nn_points: 68\n{\n1 2\nfoo bar\n}\n", ":5:");
  expect_error("version: 1\nn_points: 68\n{\n1 2 3\n}\n", ":4:");
  expect_error("version: 1\nn_points: 68\n{\n1 2\n", "not closed");
  expect_error("hello\n", ":1:");
  EXPECT_THROW(ReadPtsFile(dir / "missing.pts"), InputError);
}

TEST(LandmarksJsonTest, RoundTripKeepsMissingPointsAndConfidence) {
  ImageLandmarks landmarks;
  landmarks.backend = "dlib";
  landmarks.detector = "frontal";
  landmarks.face_box = std::array<double, 4>{1, 2, 30, 40};
  landmarks.points[3] = Landmark2d{{4.25, 5.5}, 0.75};
  landmarks.points[60] = Landmark2d{{7, 8}, 1.0};
  const ImageLandmarks copy = LandmarksFromJson(LandmarksToJson(landmarks), "test");
  EXPECT_EQ(copy.NumFound(), 2);
  EXPECT_EQ(copy.points[3]->xy, Eigen::Vector2d(4.25, 5.5));
  EXPECT_DOUBLE_EQ(copy.points[3]->confidence, 0.75);
  EXPECT_FALSE(copy.points[4].has_value());
  EXPECT_EQ(copy.backend, "dlib");
  ASSERT_TRUE(copy.face_box.has_value());
  EXPECT_DOUBLE_EQ((*copy.face_box)[3], 40);
  // No face at all is written as null and read back as empty.
  EXPECT_TRUE(LandmarksToJson(ImageLandmarks{})["landmarks"].is_null());
  EXPECT_TRUE(LandmarksFromJson(LandmarksToJson(ImageLandmarks{}), "test").Empty());
}

TEST(LandmarksJsonTest, RejectsWrongShapes) {
  EXPECT_THROW(LandmarksFromJson(Json{{"landmarks", Json::array({1, 2})}}, "x"), InputError);
  Json bad = Json::array();
  for (int i = 0; i < kNumLandmarks; ++i) bad.push_back({1.0});
  EXPECT_THROW(LandmarksFromJson(Json{{"landmarks", bad}}, "x"), InputError);
  EXPECT_THROW(LandmarksFromJson(Json::array(), "x"), InputError);
}

TEST(TruthLandmarksTest, InvisiblePointsAreMissing) {
  const auto dir = testing::MakeTempDir("truth");
  Json points = Json::array();
  for (int i = 0; i < kNumLandmarks; ++i) points.push_back({i * 1.0, i * 2.0, i % 2 == 0});
  WriteJsonFile(dir / "truth.json", Json{{"views", {{"view_000.png", {{"landmarks", points}}}}}});
  const auto truth = ReadTruthLandmarks(dir / "truth.json");
  ASSERT_EQ(truth.count("view_000.png"), 1u);
  const ImageLandmarks& view = truth.at("view_000.png");
  EXPECT_EQ(view.NumFound(), kNumLandmarks / 2);
  EXPECT_EQ(view.points[2]->xy, Eigen::Vector2d(2, 4));
  EXPECT_FALSE(view.points[3].has_value());
}

TEST(AnnotationFileTest, FoundBesideThePhoto) {
  const auto dir = testing::MakeTempDir("annotation");
  EXPECT_FALSE(FindAnnotationFile(dir / "face.png").has_value());
  WriteFileAtomic(dir / "face.pts", PtsText(68, 68));
  ASSERT_TRUE(FindAnnotationFile(dir / "face.png").has_value());
  EXPECT_EQ(ReadAnnotationFile(*FindAnnotationFile(dir / "face.png")).NumFound(), 68);
}

TEST(NormalizedMeanErrorTest, DividesByOuterEyeCornerDistance) {
  ImageLandmarks reference, estimate;
  for (int i = 0; i < kNumLandmarks; ++i) {
    reference.points[i] = Landmark2d{{i * 1.0, 0}, 1};
    estimate.points[i] = Landmark2d{{i * 1.0, 0.9}, 1};
  }
  // Corners 37 and 46 (0-based 36, 45) are 9 px apart; every point is off 0.9.
  EXPECT_NEAR(NormalizedMeanError(estimate, reference), 0.1, 1e-12);
}

TEST(LandmarksOptionsTest, CheckNamesTheKey) {
  LandmarksOptions options;
  options.backend = "magic";
  try {
    options.Check();
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("landmarks.backend"), std::string::npos);
  }
}

// Per-photo landmarks and a model's binding once shared one tag: the
// shipped bindings still load as bindings, and neither reader takes the
// other's file.
TEST(LandmarksFileTest, PerPhotoLandmarksAndBindingsAreToldApart) {
  const auto dir = testing::MakeTempDir("landmarks_kinds");
  ImageLandmarks found;
  found.points[0] = Landmark2d{{10, 20}, 0.5};
  const Json images = {{"a.jpg", LandmarksToJson(found)}};
  WriteJsonFile(dir / "new.json",
                Json{{"format", "headfit-image-landmarks/1"}, {"images", images}});
  WriteJsonFile(dir / "old.json", Json{{"format", "headfit-landmarks/1"}, {"images", images}});
  for (const char* name : {"new.json", "old.json"}) {
    const auto read = ReadLandmarksFile(dir / name);
    ASSERT_EQ(read.size(), 1u) << name;
    EXPECT_EQ(read.at("a.jpg").NumFound(), 1) << name;
    EXPECT_TRUE(testing::HasAll(
        testing::InputErrorOf([&] { ReadLandmarkMap(dir / name, 100, 100); }),
        {name, "per-photo", "\"headfit-image-landmarks/1\"", "\"headfit-landmarks/1\""}));
  }
  constexpr int kMany = std::numeric_limits<int>::max();
  for (const char* shipped : {"sample_data/model/landmarks.json", "configs/lad_landmarks.json"}) {
    const auto path = testing::SourceDir() / shipped;
    EXPECT_EQ(ReadLandmarkMap(path, kMany, kMany).bindings.size(), 68u) << shipped;
    EXPECT_TRUE(testing::HasAll(
        testing::InputErrorOf([&] { ReadLandmarksFile(path); }),
        {shipped, "landmark binding", "\"headfit-image-landmarks/1\"", "\"headfit-landmarks/1\""}));
  }
}

}  // namespace
}  // namespace headfit
