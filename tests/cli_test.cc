// The command line as a user meets it: the stage table, --help, errors as
// one line with a non-zero exit, and make-like skipping of `headfit run`.
#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/core.hpp>

#include "core/config.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "render/image_codec.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::RunHeadfit;

fs::path MakePhotoFolder(const std::string& name) {
  const fs::path dir = testing::MakeTempDir(name) / "my photos";  // a space on purpose
  fs::create_directories(dir);
  for (int i = 0; i < 3; ++i) {
    cv::Mat image(60, 80, CV_8UC3);
    cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
    WriteImageAtomic(dir / ("img_" + std::to_string(i) + ".png"), image);
  }
  return dir;
}

int CountLines(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

TEST(CliTest, HelpListsEveryCommandAndEachCommandHasHelp) {
  const auto top = RunHeadfit("--help");
  EXPECT_EQ(top.exit_code, 0);
  for (const char* command : {"run", "ingest", "landmarks", "reconstruct", "calibrate", "fit",
                              "report", "model", "synth", "eval", "options"}) {
    EXPECT_NE(top.output.find(std::string("  ") + command), std::string::npos) << command;
    const auto help = RunHeadfit(std::string(command) + " --help");
    EXPECT_EQ(help.exit_code, 0) << command << ": " << help.output;
    EXPECT_NE(help.output.find("sage"), std::string::npos) << command << ": " << help.output;
  }
}

// Every option with its default, valid values and meaning; --yaml writes
// the shipped defaults exactly.
TEST(CliTest, OptionsListsEveryOptionAndWritesTheDefaults) {
  const auto yaml = RunHeadfit("options --yaml");
  EXPECT_EQ(yaml.exit_code, 0);
  EXPECT_EQ(yaml.output, ReadFileToString(DefaultConfigPath()));
  const auto fit = RunHeadfit("options fit");
  EXPECT_EQ(fit.exit_code, 0);
  EXPECT_NE(fit.output.find("fit.tangential_weight = 0.01  (in [0, 1])"), std::string::npos)
      << fit.output;
  EXPECT_EQ(fit.output.find("calibrate."), std::string::npos) << fit.output;
  const auto unknown = RunHeadfit("options nosuch");
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_EQ(CountLines(unknown.output), 1) << unknown.output;
  EXPECT_NE(unknown.output.find("nosuch"), std::string::npos) << unknown.output;
}

TEST(CliTest, ErrorsAreOneLineWithNonZeroExit) {
  const auto unknown = RunHeadfit("frobnicate");
  EXPECT_EQ(unknown.exit_code, 2);
  const auto missing = RunHeadfit("run /nonexistent/photos -o /tmp/headfit-never");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(CountLines(missing.output), 1) << missing.output;
  EXPECT_NE(missing.output.find("/nonexistent/photos"), std::string::npos);

  const fs::path photos = MakePhotoFolder("cli-errors");
  const fs::path work = photos.parent_path() / "work";
  const auto bad_key = RunHeadfit("run '" + photos.string() + "' -o '" + work.string() +
                                  "' --to ingest --set ingest.no_such_key=1");
  EXPECT_EQ(bad_key.exit_code, 1);
  EXPECT_EQ(CountLines(bad_key.output), 1) << bad_key.output;
  EXPECT_NE(bad_key.output.find("ingest.no_such_key"), std::string::npos);
  const auto bad_value = RunHeadfit("run '" + photos.string() + "' -o '" + work.string() +
                                    "' --to ingest --set ingest.min_images=0");
  EXPECT_EQ(bad_value.exit_code, 1);
  EXPECT_NE(bad_value.output.find("ingest.min_images"), std::string::npos) << bad_value.output;
  const auto not_workspace = RunHeadfit("fit '" + photos.string() + "'");
  EXPECT_EQ(not_workspace.exit_code, 1);
  EXPECT_NE(not_workspace.output.find("not a headfit workspace"), std::string::npos);
}

TEST(CliTest, SecondRunSkipsIngestAndFromIngestRerunsIt) {
  const fs::path photos = MakePhotoFolder("cli-skip");
  const fs::path work = photos.parent_path() / "work dir";
  const std::string base = "run '" + photos.string() + "' -o '" + work.string() + "' --to ingest";
  const auto first = RunHeadfit(base);
  ASSERT_EQ(first.exit_code, 0) << first.output;
  EXPECT_NE(first.output.find("ingest: running"), std::string::npos) << first.output;
  EXPECT_TRUE(fs::exists(work / "ingest" / "images.json"));
  EXPECT_TRUE(fs::exists(work / "config.yaml"));

  const auto second = RunHeadfit(base);
  ASSERT_EQ(second.exit_code, 0) << second.output;
  EXPECT_NE(second.output.find("ingest: up to date, skipped"), std::string::npos) << second.output;

  const auto rerun = RunHeadfit(base + " --from ingest");
  ASSERT_EQ(rerun.exit_code, 0) << rerun.output;
  EXPECT_NE(rerun.output.find("ingest: running"), std::string::npos) << rerun.output;

  const auto stage = RunHeadfit("ingest '" + work.string() + "'");
  EXPECT_EQ(stage.exit_code, 0) << stage.output;
  EXPECT_NE(stage.output.find("up to date"), std::string::npos) << stage.output;
  const auto changed = RunHeadfit("ingest '" + work.string() + "' --set ingest.min_images=1");
  EXPECT_EQ(changed.exit_code, 0) << changed.output;
  EXPECT_NE(changed.output.find("options changed"), std::string::npos) << changed.output;
}

// `headfit fit --model M --calibrated C`: what C is decides the defaults
// (--correspondence, dense by default), the user's --set still wins, and
// params.json records both.
TEST(CliTest, StandaloneFitRecordsItsCorrespondenceAndExplicitOptionsWin) {
  const fs::path dir = testing::MakeTempDir("cli-standalone-fit");
  const std::string model = "'" + (testing::SourceDir() / "sample_data/model").string() + "'";
  const fs::path calibrated = dir / "my C.obj";
  ASSERT_EQ(
      RunHeadfit("model eval " + model + " --neutral -o '" + calibrated.string() + "'").exit_code,
      0);
  const std::string fit = "fit --model " + model + " -q --calibrated '" + calibrated.string() +
                          "' -o '" + dir.string() + "/";
  const auto params_of = [&](const std::string& out) {
    return ReadJsonFile(dir / out / "params.json");
  };

  const auto dense = RunHeadfit(fit + "dense'");
  ASSERT_EQ(dense.exit_code, 0) << dense.output;
  Json params = params_of("dense");
  EXPECT_EQ(params["correspondence"], "dense");
  EXPECT_EQ(params["fit_options"]["landmark_share"].get<double>(), 0.0);
  EXPECT_EQ(params["fit_options"]["tangential_weight"].get<double>(), 1.0);
  EXPECT_EQ(params["fit_options"]["estimate_pose"], true);

  const auto model_free = RunHeadfit(fit + "model-free' --correspondence model-free");
  ASSERT_EQ(model_free.exit_code, 0) << model_free.output;
  params = params_of("model-free");
  EXPECT_EQ(params["correspondence"], "model-free");
  EXPECT_EQ(params["fit_options"]["landmark_share"].get<double>(), 30.0);
  EXPECT_EQ(params["fit_options"]["tangential_weight"].get<double>(), 0.01);

  const auto explicit_set =
      RunHeadfit(fit + "set' --correspondence dense --set fit.tangential_weight=0.5");
  ASSERT_EQ(explicit_set.exit_code, 0) << explicit_set.output;
  params = params_of("set");
  EXPECT_EQ(params["fit_options"]["tangential_weight"].get<double>(), 0.5);
  EXPECT_EQ(params["fit_options"]["landmark_share"].get<double>(), 0.0);

  const auto unknown = RunHeadfit(fit + "unknown' --correspondence sparse");
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_EQ(CountLines(unknown.output), 1) << unknown.output;
  EXPECT_TRUE(testing::HasAll(unknown.output, {"--correspondence", "'sparse'", "model-free"}))
      << unknown.output;
  // A landmark term would weigh a dense C's own (noisy) landmark vertices.
  const auto landmarks = RunHeadfit(fit + "landmarks' --set fit.landmark_share=30");
  EXPECT_EQ(landmarks.exit_code, 1);
  EXPECT_EQ(CountLines(landmarks.output), 1) << landmarks.output;
  EXPECT_TRUE(testing::HasAll(landmarks.output, {"fit.landmark_share", "--correspondence dense"}))
      << landmarks.output;
  const auto missing =
      RunHeadfit("fit --model " + model + " --calibrated '" + (dir / "no such C.obj").string() +
                 "' -o '" + (dir / "missing").string() + "'");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(CountLines(missing.output), 1) << missing.output;
  EXPECT_NE(missing.output.find("no such C.obj"), std::string::npos) << missing.output;
  for (const char* failed : {"unknown", "landmarks", "missing"}) {
    EXPECT_FALSE(fs::exists(dir / failed)) << failed;
  }
}

}  // namespace
}  // namespace headfit
