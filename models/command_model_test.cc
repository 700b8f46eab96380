// The black-box model: a round trip through the shipped example generator,
// the timeout, and the checks on what a program writes.
#include "models/command_model.h"

#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "core/error.h"
#include "core/testing.h"

namespace headfit {
namespace {

const std::filesystem::path kBlackbox = testing::SourceDir() / "sample_data" / "blackbox";

class CommandModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // The example generator lives in the build tree: tell the resolver.
    setenv("HEADFIT_COMMAND_PATH",
           std::filesystem::path(HEADFIT_BLACKBOX_EXAMPLE).parent_path().c_str(), 1);
  }
};

TEST_F(CommandModelTest, RoundTripsThroughTheExampleGenerator) {
  const auto model = LoadModel(kBlackbox);
  ASSERT_EQ(model->Kind(), "command");
  EXPECT_FALSE(model->HasJacobian());
  EXPECT_THROW(model->Jacobian(model->NeutralAlpha()), NotImplementedError);
  EXPECT_EQ(model->NumParams(), 5);
  EXPECT_EQ(model->NumVertices(), 6762);
  EXPECT_EQ(model->Landmarks().bindings.size(), 68u);
  // The neutral output is the sample head's base mesh.
  const auto sample = LoadModel(testing::SourceDir() / "sample_data" / "model");
  const Vertices base = sample->Evaluate(sample->NeutralAlpha());
  model->ResetEvaluationCount();
  const Vertices neutral = model->Evaluate(model->NeutralAlpha());
  EXPECT_LT((neutral - base).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(model->GetFaces(), sample->GetFaces());
  // width alpha 1 -> raw 1: x scaled by 1 + 0.12 tanh(1.5) (others 0).
  Eigen::VectorXd alpha = model->NeutralAlpha();
  alpha[model->FindParam("width")] = 1.0;
  const Vertices wide = model->Evaluate(alpha);
  const double sx = 1.0 + 0.12 * std::tanh(1.5);
  const int far_back = 0;  // any vertex away from the nose bump works
  int checked = 0;
  for (int i = far_back; i < wide.rows(); ++i) {
    if (base(i, 2) > 0) continue;
    EXPECT_NEAR(wide(i, 0), sx * base(i, 0), 1e-9);
    EXPECT_NEAR(wide(i, 1), base(i, 1), 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  // Non-linear: the midpoint is not the average of the ends.
  Eigen::VectorXd half = model->NeutralAlpha();
  half[model->FindParam("width")] = 0.75;
  const Vertices mid = model->Evaluate(half);
  EXPECT_GT((mid - 0.5 * (wide + neutral)).cwiseAbs().maxCoeff(), 0.1);
  EXPECT_EQ(model->EvaluationCount(), 3);
}

void Write(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

TEST_F(CommandModelTest, KillsAProgramThatOverrunsTheTimeout) {
  const auto dir = testing::MakeTempDir("command_timeout");
  Write(dir / "slow.sh",
        "#!/bin/sh\n"
        "if [ -f \"$HEADFIT_PARAMS\" ] && grep -q '\"a\": 1.0' \"$HEADFIT_PARAMS\"; then sleep 30; "
        "fi\n"
        "printf 'v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nf 1 2 3\\n' > \"$HEADFIT_OUTPUT\"\n");
  std::filesystem::permissions(dir / "slow.sh", std::filesystem::perms::owner_all);
  Write(dir / "model.json", R"({"type": "command", "command": ["./slow.sh"], "timeout_s": 1.0,
      "params": [{"name": "a", "min": 0, "max": 1, "neutral": 0}]})");
  const auto model = LoadModel(dir);
  EXPECT_EQ(model->NumVertices(), 3);
  Eigen::VectorXd alpha(1);
  alpha << 1.0;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_THROW(model->Evaluate(alpha), StageError);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(seconds, 5.0);
}

TEST_F(CommandModelTest, RejectsChangingTopologyAndFailures) {
  const auto dir = testing::MakeTempDir("command_topology");
  Write(dir / "gen.sh",
        "#!/bin/sh\n"
        "printf 'v 0 0 0\\nv 1 0 0\\nv 0 1 0\\n' > \"$HEADFIT_OUTPUT\"\n"
        "if grep -q '\"a\": 1.0' \"$HEADFIT_PARAMS\"; then printf 'v 0 0 1\\n' >> "
        "\"$HEADFIT_OUTPUT\"; fi\n"
        "if grep -q '\"a\": 0.5' \"$HEADFIT_PARAMS\"; then echo broken >&2; exit 3; fi\n"
        "echo 'f 1 2 3' >> \"$HEADFIT_OUTPUT\"\n");
  std::filesystem::permissions(dir / "gen.sh", std::filesystem::perms::owner_all);
  Write(dir / "model.json", R"({"type": "command", "command": ["./gen.sh"],
      "params": [{"name": "a", "min": 0, "max": 1, "neutral": 0}]})");
  const auto model = LoadModel(dir);
  Eigen::VectorXd alpha(1);
  alpha << 1.0;
  try {
    model->Evaluate(alpha);
    FAIL() << "a changed vertex count must be rejected";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("4 vertices, the first run 3"), std::string::npos)
        << e.what();
  }
  alpha << 0.5;
  try {
    model->Evaluate(alpha);
    FAIL() << "a failing program must be reported";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("exit status 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("broken"), std::string::npos) << e.what();
  }
  Write(dir / "model.json", R"({"type": "command", "command": ["./gen.sh"], "vertices": 7,
      "params": [{"name": "a", "min": 0, "max": 1, "neutral": 0}]})");
  EXPECT_THROW(LoadModel(dir), InputError);
}

}  // namespace
}  // namespace headfit
