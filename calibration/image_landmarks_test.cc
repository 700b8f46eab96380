#include "calibration/image_landmarks.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

using testing::HasAll;
using testing::InputErrorOf;

ImageLandmarksFile SomeLandmarks() {
  ImageLandmarksFile file;
  ImageLandmarks found;
  found.points[0] = Landmark2d{{10.25, 20.5}, 0.5};
  found.points[67] = Landmark2d{{1.0 / 3.0, 7}, 1.0};
  found.backend = "dlib";
  found.detector = "frontal";
  found.face_box = std::array<double, 4>{1, 2, 30, 40};
  found.silhouette = "silhouettes/a.png";
  file.images["a.jpg"] = {found, 640, 480};
  file.images["b.jpg"] = {ImageLandmarks{}, 640, 480};  // no face found
  return file;
}

TEST(ImageLandmarksFileTest, RoundTripsByteForByte) {
  const auto dir = testing::MakeTempDir("image_landmarks_file");
  ImageLandmarksFile file = SomeLandmarks();
  file.guided_by_geometry = true;
  WriteImageLandmarksFile(dir / "landmarks.json", file);
  const Json json = ReadJsonFile(dir / "landmarks.json");
  EXPECT_EQ(json["format"], "headfit-image-landmarks/1");
  EXPECT_EQ(json["guided_by_geometry"], true);
  EXPECT_EQ(json["images"]["a.jpg"]["width"], 640);
  EXPECT_TRUE(json["images"]["b.jpg"]["landmarks"].is_null());
  const ImageLandmarksFile read = ReadImageLandmarksFile(dir / "landmarks.json");
  ASSERT_EQ(read.images.size(), 2u);
  const ImageLandmarks& a = read.images.at("a.jpg").landmarks;
  EXPECT_EQ(a.NumFound(), 2);
  EXPECT_EQ(a.points[67]->xy.x(), 1.0 / 3.0);
  EXPECT_EQ(a.points[0]->confidence, 0.5);
  EXPECT_EQ(a.silhouette, "silhouettes/a.png");
  EXPECT_EQ(read.images.at("a.jpg").height, 480);
  EXPECT_EQ(read.guided_by_geometry, true);
  WriteImageLandmarksFile(dir / "again.json", read);
  EXPECT_EQ(ReadFileToString(dir / "again.json"), ReadFileToString(dir / "landmarks.json"));
  // The landmarks stage's file has no guidance record.
  WriteImageLandmarksFile(dir / "detected.json", SomeLandmarks());
  EXPECT_FALSE(ReadJsonFile(dir / "detected.json").contains("guided_by_geometry"));
  EXPECT_FALSE(ReadImageLandmarksFile(dir / "detected.json").guided_by_geometry.has_value());
}

TEST(ImageLandmarksFileTest, NamesTheFileTheImageAndTheField) {
  const auto dir = testing::MakeTempDir("image_landmarks_fields");
  WriteJsonFile(dir / "newer.json",
                {{"format", "headfit-image-landmarks/2"}, {"images", Json::object()}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadImageLandmarksFile(dir / "newer.json"); }),
                     {"newer.json", "version 2"}));
  WriteJsonFile(dir / "short.json", {{"format", "headfit-image-landmarks/1"},
                                     {"images", {{"a.jpg", {{"landmarks", {{1, 2}}}}}}}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadImageLandmarksFile(dir / "short.json"); }),
                     {"short.json", "image 'a.jpg'", "68"}));
  Json entry = LandmarksToJson(ImageLandmarks{});
  entry["width"] = "wide";
  WriteJsonFile(dir / "width.json",
                {{"format", "headfit-image-landmarks/1"}, {"images", {{"a.jpg", entry}}}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadImageLandmarksFile(dir / "width.json"); }),
                     {"width.json", "image 'a.jpg'", "\"width\""}));
}

}  // namespace
}  // namespace headfit
