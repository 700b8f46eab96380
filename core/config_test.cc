#include "core/config.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace headfit {
namespace {

const char* kDefaults = R"(
fit:
  solver: ceres     # comment
  max_iterations: 100
  tolerance: 1.0e-9
  estimate_pose: false
  weights: [1.0, 2.0]
landmarks:
  backend: auto
)";

TEST(ConfigTest, ReadsTypedValues) {
  const Config config = Config::FromYamlText(kDefaults, "defaults");
  EXPECT_EQ(config.GetString("fit.solver"), "ceres");
  EXPECT_EQ(config.GetInt("fit.max_iterations"), 100);
  EXPECT_DOUBLE_EQ(config.GetDouble("fit.tolerance"), 1e-9);
  EXPECT_FALSE(config.GetBool("fit.estimate_pose"));
  EXPECT_EQ(config.GetDoubleList("fit.weights"), (std::vector<double>{1.0, 2.0}));
}

TEST(ConfigTest, UserFileOverridesDefaultsAndSetOverridesBoth) {
  Config config = Config::FromYamlText(kDefaults, "defaults");
  config.MergeYamlText("fit:\n  solver: gd\n  max_iterations: 5\n", "user.yaml");
  EXPECT_EQ(config.GetString("fit.solver"), "gd");
  config.ApplyOverride("fit.solver=irls");
  config.ApplyOverride("fit.tolerance=1");  // an integer is a valid number
  EXPECT_EQ(config.GetString("fit.solver"), "irls");
  EXPECT_EQ(config.GetInt("fit.max_iterations"), 5);
  EXPECT_DOUBLE_EQ(config.GetDouble("fit.tolerance"), 1.0);
}

TEST(ConfigTest, UnknownKeyIsAnErrorNamingTheKey) {
  Config config = Config::FromYamlText(kDefaults, "defaults");
  try {
    config.MergeYamlText("fit:\n  solvr: gd\n", "user.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("user.yaml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("fit.solvr"), std::string::npos);
  }
  EXPECT_THROW(config.ApplyOverride("nosuch.key=1"), InputError);
  EXPECT_THROW(config.ApplyOverride("fit=1"), InputError);
}

TEST(ConfigTest, WrongTypeIsAnErrorNamingTheKey) {
  Config config = Config::FromYamlText(kDefaults, "defaults");
  try {
    config.ApplyOverride("fit.max_iterations=many");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fit.max_iterations"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("integer"), std::string::npos);
  }
  EXPECT_THROW(config.ApplyOverride("fit.max_iterations=2.5"), InputError);
  EXPECT_THROW(config.ApplyOverride("fit.estimate_pose=3"), InputError);
  EXPECT_THROW(config.ApplyOverride("fit.weights=7"), InputError);
  EXPECT_THROW(config.ApplyOverride("missing-equals"), InputError);
}

TEST(ConfigTest, MalformedYamlNamesTheFile) {
  Config config = Config::FromYamlText(kDefaults, "defaults");
  try {
    config.MergeYamlText("fit: [unclosed\n", "bad.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos);
  }
}

TEST(ConfigTest, YamlRoundTripKeepsValuesAndTypes) {
  Config config = Config::FromYamlText(kDefaults, "defaults");
  const Config again = Config::FromYamlText(config.ToYaml(), "roundtrip");
  EXPECT_EQ(again.AsJson(), config.AsJson());
}

TEST(ConfigTest, ShippedDefaultsLoadAndEveryStageHasASection) {
  const Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  for (const char* stage :
       {"ingest", "landmarks", "reconstruct", "calibrate", "fit", "report", "model"}) {
    EXPECT_TRUE(config.AsJson().contains(stage)) << stage;
  }
}

}  // namespace
}  // namespace headfit
