#include "pipeline/calibrate_files.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

using testing::HasAll;
using testing::InputErrorOf;

AlignmentFile SomeAlignment() {
  AlignmentFile file;
  file.world_from_model.scale = 123.456;
  file.world_from_model.rotation =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  file.world_from_model.translation = Eigen::Vector3d(1.5, -2.25, 1.0 / 3.0);
  file.model_units = "dm";
  file.world_units = "mm";
  file.warnings = {"few landmarks"};
  file.diagnostics = {{"rigid", {{"rms", 0.5}}}};
  return file;
}

TEST(AlignmentFileTest, RoundTripsWithTheFormerKeys) {
  const auto dir = testing::MakeTempDir("alignment_file");
  const AlignmentFile file = SomeAlignment();
  WriteAlignmentFile(dir / "alignment.json", file);
  const AlignmentFile back = ReadAlignmentFile(dir / "alignment.json");
  EXPECT_EQ(back, file);
  EXPECT_EQ(back.world_from_model.Matrix(), file.world_from_model.Matrix());
  // The JSON calibrate wrote by hand before: existing workspaces hold it.
  const Json former = {{"format", "headfit-alignment/1"},
                       {"world_from_model", file.world_from_model.ToJson()},
                       {"model_units", "dm"},
                       {"world_units", "mm"},
                       {"warnings", {"few landmarks"}},
                       {"diagnostics", file.diagnostics}};
  EXPECT_EQ(ReadFileToString(dir / "alignment.json"), former.dump(2) + "\n");
}

TEST(AlignmentFileTest, RejectsAnotherKindOfFileAndNewerVersions) {
  const auto dir = testing::MakeTempDir("alignment_tags");
  WriteAlignmentFile(dir / "good.json", SomeAlignment());
  Json json = ReadJsonFile(dir / "good.json");
  json["format"] = "headfit-cameras/1";
  WriteJsonFile(dir / "other.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "other.json"); }),
                     {"other.json", "\"headfit-cameras/1\"", "\"headfit-alignment/1\""}));
  json["format"] = "headfit-alignment/2";
  WriteJsonFile(dir / "newer.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "newer.json"); }),
                     {"newer.json", "\"headfit-alignment/2\"", "up to version 1"}));
}

TEST(AlignmentFileTest, RejectsMissingOrBadFieldsNamingThem) {
  const auto dir = testing::MakeTempDir("alignment_fields");
  WriteAlignmentFile(dir / "good.json", SomeAlignment());
  const Json good = ReadJsonFile(dir / "good.json");
  for (const char* key : {"world_from_model", "model_units", "world_units"}) {
    Json json = good;
    json.erase(key);
    WriteJsonFile(dir / "a.json", json);
    EXPECT_TRUE(
        HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "a.json"); }),
               {"a.json", "missing required field", (std::string("\"") + key + "\"").c_str()}))
        << key;
  }
  Json json = good;
  json["world_from_model"].erase("rotation");
  WriteJsonFile(dir / "a.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "a.json"); }),
                     {"a.json", "world_from_model", "\"rotation\""}));
  json = good;
  json["world_from_model"]["matrix"][0][1] = 5.0;  // no longer s * R
  WriteJsonFile(dir / "a.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "a.json"); }),
                     {"a.json", "world_from_model.matrix", "similarity"}));
  json = good;
  json["world_from_model"]["translation"][0] = 99.0;  // the matrix says otherwise
  WriteJsonFile(dir / "a.json", json);
  EXPECT_TRUE(
      HasAll(InputErrorOf([&] { ReadAlignmentFile(dir / "a.json"); }), {"a.json", "disagrees"}));
}

}  // namespace
}  // namespace headfit
