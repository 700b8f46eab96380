#include "calibration/image_set.h"

#include <gtest/gtest.h>

#include <string>

#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

PhotoInfo Photo(const std::string& name, int width, int height, const std::string& model = "",
                std::optional<double> focal_mm = std::nullopt) {
  PhotoInfo photo;
  photo.name = name;
  photo.width = width;
  photo.height = height;
  if (!model.empty()) photo.camera_make = "Maker";
  photo.camera_model = model;
  photo.exif_focal_mm = focal_mm;
  return photo;
}

TEST(PhotosShareOneCameraTest, SameSizeAndCameraShare) {
  ImageSet renders;  // synthetic: no EXIF at all
  for (const char* name : {"a.png", "b.png", "c.png"}) renders.images.push_back(Photo(name, 1024, 768));
  const CameraSharing no_exif = PhotosShareOneCamera(renders);
  EXPECT_TRUE(no_exif.shared) << no_exif.reason;
  EXPECT_NE(no_exif.reason.find("no EXIF"), std::string::npos) << no_exif.reason;

  ImageSet phone;
  for (const char* name : {"1.jpg", "2.jpg"}) phone.images.push_back(Photo(name, 4032, 3024, "P7", 4.2));
  const CameraSharing same = PhotosShareOneCamera(phone);
  EXPECT_TRUE(same.shared) << same.reason;
  EXPECT_NE(same.reason.find("P7"), std::string::npos) << same.reason;
}

TEST(PhotosShareOneCameraTest, RigsAndZoomsGetOneCameraEach) {
  // A rig of six 1000x1000 cameras, two of them 998 px wide.
  ImageSet rig;
  for (int i = 0; i < 6; ++i) {
    rig.images.push_back(Photo("cam" + std::to_string(i) + ".jpg", i == 2 || i == 4 ? 998 : 1000, 1000));
  }
  const CameraSharing sizes = PhotosShareOneCamera(rig);
  EXPECT_FALSE(sizes.shared);
  EXPECT_NE(sizes.reason.find("cam2.jpg 998x1000"), std::string::npos) << sizes.reason;

  ImageSet two_phones;
  two_phones.images = {Photo("1.jpg", 4032, 3024, "P7", 4.2), Photo("2.jpg", 4032, 3024, "S9", 4.2)};
  EXPECT_FALSE(PhotosShareOneCamera(two_phones).shared);

  ImageSet zoomed;
  zoomed.images = {Photo("1.jpg", 4032, 3024, "P7", 4.2), Photo("2.jpg", 4032, 3024, "P7", 8.4)};
  const CameraSharing zoom = PhotosShareOneCamera(zoomed);
  EXPECT_FALSE(zoom.shared);
  EXPECT_NE(zoom.reason.find("zoom"), std::string::npos) << zoom.reason;

  ImageSet sidecar;
  sidecar.images = {Photo("a.png", 640, 480), Photo("b.png", 640, 480)};
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 500;
  k.cx = 320;
  k.cy = 240;
  sidecar.images[0].intrinsics = k;
  sidecar.images[1].intrinsics = k;
  EXPECT_TRUE(PhotosShareOneCamera(sidecar).shared);
  sidecar.images[1].intrinsics->fx = 700;
  EXPECT_FALSE(PhotosShareOneCamera(sidecar).shared);
}

TEST(ReadImageSetTest, UprightCopiesLiveInTheImageFolder) {
  const auto dir = testing::MakeTempDir("image-set");
  WriteFileAtomic(dir / "images.json", R"({"format": "headfit-images/1",
    "photos_dir": "/photos", "image_dir": "/work/ingest/images",
    "images": [{"name": "a.jpg", "path": "/work/ingest/images/a.jpg",
                "source_path": "/photos/a.jpg", "width": 768, "height": 1024,
                "exif": {"make": "Maker", "model": "P7", "focal_mm": 4.2}},
               {"name": "b.jpg", "width": 768, "height": 1024}]})");
  const ImageSet set = ReadImageSet(dir / "images.json");
  EXPECT_EQ(set.photos_dir, "/photos");
  EXPECT_EQ(set.image_dir, "/work/ingest/images");
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_EQ(set.images[0].path, "/work/ingest/images/a.jpg");
  EXPECT_EQ(set.images[0].source_path, "/photos/a.jpg");
  EXPECT_EQ(set.images[0].camera_model, "P7");
  EXPECT_EQ(set.images[0].exif_focal_mm, 4.2);
  // An entry without paths (older files) is found in the image folder.
  EXPECT_EQ(set.images[1].path, "/work/ingest/images/b.jpg");
  EXPECT_EQ(set.images[1].source_path, "/work/ingest/images/b.jpg");
}

TEST(ReadImageSetTest, RefusesOtherFilesAndNewerVersionsNamingBothTags) {
  const auto dir = testing::MakeTempDir("image-set-tags");
  WriteFileAtomic(dir / "cameras.json", R"({"format": "headfit-cameras/1", "images": []})");
  EXPECT_TRUE(testing::HasAll(
      testing::InputErrorOf([&] { ReadImageSet(dir / "cameras.json"); }),
      {"cameras.json", "\"headfit-cameras/1\"", "\"headfit-images/1\"", "headfit ingest"}));
  WriteFileAtomic(dir / "newer.json", R"({"format": "headfit-images/2", "images": []})");
  EXPECT_TRUE(testing::HasAll(testing::InputErrorOf([&] { ReadImageSet(dir / "newer.json"); }),
                              {"newer.json", "version 2"}));
}

}  // namespace
}  // namespace headfit
