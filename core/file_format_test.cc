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

}  // namespace
}  // namespace headfit
