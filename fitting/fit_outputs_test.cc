#include "fitting/fit_outputs.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "core/testing.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

using testing::HasAll;
using testing::InputErrorOf;

TEST(FitOutputsTest, WritesEveryFileWithTheDocumentedKeys) {
  const auto model = testing::MakeTestModel(testing::TestModelSpec{});
  Eigen::VectorXd truth = Eigen::VectorXd::Constant(model->NumParams(), 0.25);
  FitOptions options;
  options.estimate_pose = true;
  const FitResult r = FitModel(*model, model->Evaluate(truth), options);
  const auto dir = testing::MakeTempDir("fit_outputs");
  WriteFitOutputs(dir, *model, r);
  const Json params = ReadJsonFile(dir / "params.json");
  for (const char* key : {"model", "params", "raw_values", "loss", "solver", "iterations",
                          "model_evaluations", "time_ms", "identifiability"}) {
    EXPECT_TRUE(params.contains(key)) << key;
  }
  EXPECT_EQ(params["params"].size(), static_cast<size_t>(model->NumParams()));
  const auto& p1 = model->Params()[1];
  EXPECT_NEAR(params["params"][p1.name].get<double>(), 0.25, 1e-4);
  EXPECT_NEAR(params["raw_values"][p1.name].get<double>(), p1.ToRaw(0.25), 1e-3);
  EXPECT_TRUE(params["identifiability"][p1.name].contains("flags"));
  const Mesh fitted = ReadMesh(dir / "fitted.obj");
  EXPECT_EQ(fitted.num_vertices(), model->NumVertices());
  EXPECT_EQ(fitted.num_faces(), model->GetFaces().rows());
  const std::string residuals = ReadFileToString(dir / "residuals.ply");
  EXPECT_NE(residuals.find("property double residual"), std::string::npos);
  EXPECT_NE(residuals.find("red"), std::string::npos);
  const std::string weights = ReadFileToString(dir / "weights.ply");
  for (const char* name : {"nu", "region", "phi", "omega"}) {
    EXPECT_NE(weights.find(std::string("property double ") + name), std::string::npos) << name;
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "pose.json"));
}

TEST(FitParamsFileTest, RoundTripsWhatTheFitWrote) {
  const auto model = testing::MakeTestModel(testing::TestModelSpec{});
  const FitResult r = FitModel(
      *model, model->Evaluate(Eigen::VectorXd::Constant(model->NumParams(), 0.3)), FitOptions{});
  const auto dir = testing::MakeTempDir("fit_params_file");
  WriteFitOutputs(dir, *model, r);
  const Json json = ReadJsonFile(dir / "params.json");
  EXPECT_EQ(json["format"], "headfit-params/1");
  const FitParamsFile file = ReadFitParamsFile(dir / "params.json");
  EXPECT_EQ(file, MakeFitParamsFile(*model, r));
  EXPECT_EQ(file.params.size(), static_cast<size_t>(model->NumParams()));
  EXPECT_EQ(file.model_evaluations, r.model_evaluations);
  // Written again, the same bytes.
  WriteFitParamsFile(dir / "again.json", file);
  EXPECT_EQ(ReadFileToString(dir / "again.json"), ReadFileToString(dir / "params.json"));
}

TEST(FitParamsFileTest, ReadsUntaggedFilesAndRefusesOtherTags) {
  const auto dir = testing::MakeTempDir("fit_params_tags");
  WriteJsonFile(dir / "untagged.json", {{"params", {{"width", 0.25}}}});
  const FitParamsFile untagged = ReadFitParamsFile(dir / "untagged.json");
  EXPECT_EQ(untagged.params.at("width"), 0.25);
  EXPECT_TRUE(untagged.identifiability.is_null());
  WriteJsonFile(dir / "other.json", {{"format", "headfit-cameras/1"}, {"params", Json::object()}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadFitParamsFile(dir / "other.json"); }),
                     {"other.json", "headfit-cameras/1", "headfit-params/1"}));
  WriteJsonFile(dir / "newer.json", {{"format", "headfit-params/2"}, {"params", Json::object()}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadFitParamsFile(dir / "newer.json"); }),
                     {"newer.json", "version 2"}));
}

TEST(FitParamsFileTest, NamesTheFileAndTheField) {
  const auto dir = testing::MakeTempDir("fit_params_fields");
  WriteJsonFile(dir / "none.json", {{"format", "headfit-params/1"}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadFitParamsFile(dir / "none.json"); }),
                     {"none.json", "\"params\""}));
  WriteJsonFile(dir / "text.json", {{"params", {{"nose", "high"}}}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadFitParamsFile(dir / "text.json"); }),
                     {"text.json", "params", "nose", "number"}));
  WriteJsonFile(dir / "loss.json", {{"params", Json::object()}, {"loss", "low"}});
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadFitParamsFile(dir / "loss.json"); }),
                     {"loss.json", "\"loss\""}));
}

}  // namespace
}  // namespace headfit
