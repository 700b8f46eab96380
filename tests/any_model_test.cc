// A model without a landmark map: `headfit model landmarks` binds the 68
// landmarks by detection on renders of O, and `run` does so by itself, once
// per version of the model's files. AnyModelTest (default suite) checks the
// options' errors; AnyModelSlowTest renders and detects (dlib), so it is
// labelled slow.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "core/testing.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::RunHeadfit;

fs::path SampleModel() { return testing::SourceDir() / "sample_data" / "model"; }
fs::path SamplePhotos() { return testing::SourceDir() / "sample_data" / "photos"; }

// The sample model without its landmarks.json.
fs::path ModelWithoutLandmarks(const fs::path& root) {
  const fs::path dir = root / "model";
  fs::copy(SampleModel(), dir, fs::copy_options::recursive);
  fs::remove(dir / "landmarks.json");
  Json json = ReadJsonFile(dir / "model.json");
  json.erase("landmarks");
  WriteFileAtomic(dir / "model.json", json.dump(2));
  return dir;
}

TEST(AnyModelTest, AMissingLandmarksFileIsOneClearError) {
  const auto result = RunHeadfit("model info '" + SampleModel().string() +
                                 "' --set model.landmarks=/nonexistent/landmarks.json");
  EXPECT_NE(result.exit_code, 0);
  EXPECT_NE(result.output.find("/nonexistent/landmarks.json"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("model.landmarks"), std::string::npos) << result.output;
}

TEST(AnyModelTest, ALandmarksFileForAnotherMeshIsOneClearError) {
  const fs::path root = testing::MakeTempDir("any-model-bad-map");
  WriteFileAtomic(
      root / "landmarks.json",
      R"({"format": "headfit-landmarks/1", "landmarks": [{"ibug": 1, "vertex": 99999999}]})");
  const auto result =
      RunHeadfit("model info '" + SampleModel().string() + "' --set model.landmarks='" +
                 (root / "landmarks.json").string() + "'");
  EXPECT_NE(result.exit_code, 0);
  EXPECT_NE(result.output.find((root / "landmarks.json").string()), std::string::npos)
      << result.output;
}

TEST(AnyModelSlowTest, BindsTheSampleModelsLandmarks) {
  const fs::path root = testing::MakeTempDir("any-model-bind");
  const fs::path out = root / "landmarks.json";
  const fs::path report_path = root / "report.json";
  const auto result = RunHeadfit("model landmarks '" + SampleModel().string() + "' -o '" +
                                 out.string() + "' --report '" + report_path.string() + "'");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Json map = ReadJsonFile(out);
  EXPECT_EQ(map["format"], "headfit-landmarks/1");
  EXPECT_EQ(map["landmarks"].size(), 68u);
  const Json report = ReadJsonFile(report_path);
  // The sample head is mirror-symmetric, so is its binding.
  EXPECT_TRUE(report["symmetric"].get<bool>());
  std::vector<double> spreads;
  for (const Json& l : report["landmarks"]) {
    EXPECT_TRUE(l["bound"].get<bool>()) << l.dump();
    spreads.push_back(l["spread_rel_eye_distance"].get<double>());
  }
  std::sort(spreads.begin(), spreads.end());
  // The views agree on each landmark to a few hundredths of the eye distance.
  EXPECT_LT(spreads[spreads.size() / 2], 0.03);
  // The renders show the skin alone (no eyes, brows or lips painted from
  // the model's own map), so dlib finds the face from its relief only: in at
  // least two thirds of the renders, and the binding projected back lies
  // within 25 px (0.15 of the eye distance at 800 px) of its points in the
  // median render (measured 10 of 15, 8.3 px).
  EXPECT_LE(report["views_without_face"].size(), 5u);
  std::vector<double> reprojection;
  for (const auto& [view, px] : report["inner_reprojection_median_px"].items()) {
    reprojection.push_back(px.get<double>());
  }
  ASSERT_FALSE(reprojection.empty());
  std::sort(reprojection.begin(), reprojection.end());
  EXPECT_LT(reprojection[reprojection.size() / 2], 25.0);
  // Against the hand-made map: issue 25 asks for 2 % of the head height;
  // from the relief alone it is 5.05 % (measured), bounded here so that it
  // does not get worse.
  EXPECT_LT(report["own_binding_inner_median_rel_height"].get<double>(), 0.07);
}

TEST(AnyModelSlowTest, RunBindsAModelWithoutLandmarksOnce) {
  const fs::path root = testing::MakeTempDir("any-model-run");
  const fs::path model = ModelWithoutLandmarks(root);
  const fs::path work = root / "work";
  const auto run = RunHeadfit("run '" + SamplePhotos().string() + "' -o '" + work.string() +
                              "' --model '" + model.string() + "' --set landmarks.backend=dlib -q");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("has no landmarks; binding them"), std::string::npos) << run.output;
  std::vector<fs::path> bound;
  for (const auto& entry : fs::directory_iterator(work / "model")) {
    if (entry.path().extension() == ".json" &&
        entry.path().string().find(".report.") == std::string::npos) {
      bound.push_back(entry.path());
    }
  }
  ASSERT_EQ(bound.size(), 1u);
  const auto eval = RunHeadfit("eval '" + work.string() + "' --truth '" +
                               (SamplePhotos() / "truth.json").string() + "' -q");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  // As good as with the model's hand-made map and dlib (0.096 on these
  // photos; 0.101 measured with the bound one).
  EXPECT_LT(ReadJsonFile(work / "eval.json")["param_mae"].get<double>(), 0.15);
  // A stage run again uses the binding it made.
  const auto again = RunHeadfit("calibrate '" + work.string() + "' --force");
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(again.output.find("has no landmarks; binding them"), std::string::npos) << again.output;
}

}  // namespace
}  // namespace headfit
