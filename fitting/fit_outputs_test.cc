#include "fitting/fit_outputs.h"

#include <gtest/gtest.h>

#include "core/file_util.h"
#include "core/mesh.h"
#include "core/testing.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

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

}  // namespace
}  // namespace headfit
