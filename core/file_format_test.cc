#include "core/file_format.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/testing.h"

namespace headfit {
namespace {

using testing::HasAll;

const FileFormat kCameras{"headfit-cameras", 2, {"headfit-old-cameras"}};

std::string ErrorOf(const nlohmann::json& json) {
  try {
    CheckFileFormat(json, "/w/cameras.json", kCameras);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(FileFormatTest, AcceptsItsOwnAndOlderVersionsAndOldNames) {
  EXPECT_EQ(CheckFileFormat({{"format", "headfit-cameras/2"}}, "x", kCameras), 2);
  EXPECT_EQ(CheckFileFormat({{"format", "headfit-cameras/1"}}, "x", kCameras), 1);
  EXPECT_EQ(CheckFileFormat({{"format", "headfit-old-cameras/1"}}, "x", kCameras), 1);
  EXPECT_EQ(kCameras.Tag(), "headfit-cameras/2");
}

TEST(FileFormatTest, RejectsOtherKindsNamingFileAndBothTags) {
  EXPECT_TRUE(HasAll(ErrorOf({{"format", "headfit-landmarks3d/1"}}),
                     {"/w/cameras.json", "headfit-landmarks3d/1", "headfit-cameras/2"}));
  EXPECT_TRUE(HasAll(ErrorOf({{"images", nlohmann::json::object()}}),
                     {"/w/cameras.json", "no \"format\"", "headfit-cameras/2"}));
  EXPECT_TRUE(HasAll(ErrorOf({{"format", 3}}), {"not a string"}));
  EXPECT_TRUE(HasAll(ErrorOf({{"format", "headfit-cameras"}}), {"no version number"}));
  EXPECT_TRUE(HasAll(ErrorOf({{"format", "headfit-cameras/x"}}), {"no version number"}));
  EXPECT_TRUE(HasAll(ErrorOf({{"format", "headfit-cameras/0"}}), {"no version number"}));
  EXPECT_TRUE(HasAll(ErrorOf(nlohmann::json::array()), {"no \"format\""}));
}

TEST(FileFormatTest, RejectsNewerVersionsNamingFoundAndSupported) {
  EXPECT_TRUE(HasAll(ErrorOf({{"format", "headfit-cameras/3"}}),
                     {"/w/cameras.json", "headfit-cameras/3", "version 3", "up to version 2",
                      "headfit-cameras/2"}));
}

TEST(FileFormatTest, RequiredFieldNamesFilePlaceAndKey) {
  const nlohmann::json entry = {{"fx", 1.0}};
  EXPECT_EQ(RequiredField(entry, "fx", "f.json", "image 'a'").get<double>(), 1.0);
  try {
    RequiredField(entry, "fy", "f.json", "image 'a'");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "f.json: image 'a': missing required field \"fy\"");
  }
}

// The per-photo landmarks and a model's binding were both tagged
// "headfit-landmarks/1": old files of either kind still load, and each
// reader refuses the other's file naming the file and both tags.
TEST(FileFormatTest, TellsPerPhotoLandmarksFromABinding) {
  const nlohmann::json per_photo_old = {{"format", "headfit-landmarks/1"},
                                        {"images", nlohmann::json::object()}};
  const nlohmann::json per_photo = {{"format", "headfit-image-landmarks/1"},
                                    {"images", nlohmann::json::object()}};
  const nlohmann::json binding = {{"format", "headfit-landmarks/1"},
                                  {"landmarks", {{{"ibug", 1}, {"vertex", 3}}}}};
  const nlohmann::json untagged_binding = {{"landmarks", {{{"ibug", 1}, {"vertex", 3}}}}};
  EXPECT_NO_THROW(CheckImageLandmarksFormat(per_photo, "lm.json"));
  EXPECT_NO_THROW(CheckImageLandmarksFormat(per_photo_old, "lm.json"));
  EXPECT_NO_THROW(CheckLandmarkBindingFormat(binding, "b.json"));
  EXPECT_NO_THROW(CheckLandmarkBindingFormat(untagged_binding, "b.json"));
  EXPECT_EQ(kImageLandmarksFormat.Tag(), "headfit-image-landmarks/1");
  EXPECT_EQ(kLandmarkBindingFormat.Tag(), "headfit-landmarks/1");

  const auto both = {"\"headfit-image-landmarks/1\"", "\"headfit-landmarks/1\""};
  const std::string binding_as_photos =
      testing::InputErrorOf([&] { CheckImageLandmarksFormat(binding, "/w/model/landmarks.json"); });
  EXPECT_TRUE(HasAll(binding_as_photos, both));
  EXPECT_TRUE(HasAll(binding_as_photos, {"/w/model/landmarks.json", "landmark binding"}));
  EXPECT_TRUE(
      HasAll(testing::InputErrorOf([&] { CheckImageLandmarksFormat(untagged_binding, "b.json"); }),
             {"b.json", "no \"format\"", "headfit-image-landmarks/1"}));
  for (const auto& photos : {per_photo, per_photo_old}) {
    const std::string photos_as_binding = testing::InputErrorOf(
        [&] { CheckLandmarkBindingFormat(photos, "/w/landmarks/landmarks.json"); });
    EXPECT_TRUE(HasAll(photos_as_binding, both));
    EXPECT_TRUE(HasAll(photos_as_binding, {"/w/landmarks/landmarks.json", "per-photo"}));
  }
  EXPECT_TRUE(HasAll(testing::InputErrorOf([&] {
                       CheckImageLandmarksFormat({{"format", "headfit-image-landmarks/2"},
                                                  {"images", nlohmann::json::object()}},
                                                 "lm.json");
                     }),
                     {"lm.json", "headfit-image-landmarks/2", "up to version 1"}));
  EXPECT_TRUE(HasAll(testing::InputErrorOf([&] {
                       CheckLandmarkBindingFormat({{"format", "headfit-landmarks/2"},
                                                   {"landmarks", nlohmann::json::array()}},
                                                  "b.json");
                     }),
                     {"b.json", "headfit-landmarks/2", "up to version 1"}));
}

}  // namespace
}  // namespace headfit
