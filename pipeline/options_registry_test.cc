#include <gtest/gtest.h>

#include <set>

#include "calibration/calibrate.h"
#include "calibration/head_segmentation.h"
#include "calibration/landmarks.h"
#include "calibration/reconstruction.h"
#include "core/config.h"
#include "core/error.h"
#include "core/file_util.h"
#include "fitting/fit_options.h"
#include "models/model.h"
#include "pipeline/stage.h"
#include "render/appearance.h"

namespace headfit {
namespace {

// The shipped file is what the declarations write: editing one without the
// other fails here, so XxxOptions{} is what `headfit run` uses.
TEST(OptionsRegistryTest, DefaultYamlIsWhatTheSchemasWrite) {
  EXPECT_EQ(ReadFileToString(DefaultConfigPath()), DefaultOptionsYaml())
      << "configs/default.yaml differs from the options' declarations; regenerate it with "
         "`build/headfit options --yaml > configs/default.yaml`";
}

// Reading the generated defaults back gives every struct's own defaults:
// the YAML's number formatting keeps each value and type.
TEST(OptionsRegistryTest, DefaultConfigReadsBackAsDefaultStructs) {
  const Config config = Config::FromYamlText(DefaultOptionsYaml(), "generated");
  EXPECT_EQ(FitOptions::Schema().Values(FitOptions::FromConfig(config)),
            FitOptions::Schema().Values(FitOptions{}));
  EXPECT_EQ(CalibrateOptions::Schema().Values(CalibrateOptions::FromConfig(config)),
            CalibrateOptions::Schema().Values(CalibrateOptions{}));
  EXPECT_EQ(ReconstructOptions::Schema().Values(ReconstructOptions::FromConfig(config)),
            ReconstructOptions::Schema().Values(ReconstructOptions{}));
  EXPECT_EQ(LandmarksOptions::Schema().Values(LandmarksOptions::FromConfig(config)),
            LandmarksOptions::Schema().Values(LandmarksOptions{}));
  EXPECT_EQ(HeadSegmentationOptions::Schema().Values(HeadSegmentationOptions::FromConfig(config)),
            HeadSegmentationOptions::Schema().Values(HeadSegmentationOptions{}));
  EXPECT_NO_THROW(CheckAllStageOptions(config));
}

// Every key of the file is declared once, and every declared key is in it.
TEST(OptionsRegistryTest, EveryKeyIsDeclaredOnce) {
  std::set<std::string> declared;
  for (const OptionList* list : AllOptionSchemas()) {
    for (const OptionInfo& info : list->Describe()) {
      const std::string key = list->section() + "." + info.key;
      EXPECT_TRUE(declared.insert(key).second) << key << " is declared twice";
      EXPECT_FALSE(info.doc.empty()) << key << " has no documentation";
    }
  }
  const Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  std::set<std::string> in_file;
  for (auto section = config.AsJson().begin(); section != config.AsJson().end(); ++section) {
    for (auto it = section.value().begin(); it != section.value().end(); ++it) {
      in_file.insert(section.key() + "." + it.key());
    }
  }
  EXPECT_EQ(declared, in_file);
}

// Values outside a declared range are rejected with the key's name, and
// Check() on structs built in code applies the same rules.
TEST(OptionsRegistryTest, DeclaredRangesAreChecked) {
  const auto rejects = [](const std::string& assignment, const std::string& key) {
    const Config config = Config::Load(DefaultConfigPath(), std::nullopt, {assignment});
    try {
      CheckAllStageOptions(config);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      return true;
    }
    return false;
  };
  EXPECT_TRUE(rejects("fit.tangential_weight=1.5", "fit.tangential_weight"));
  EXPECT_TRUE(rejects("fit.solver=newton", "fit.solver"));
  EXPECT_TRUE(rejects("calibrate.trim_fraction=0", "calibrate.trim_fraction"));
  EXPECT_TRUE(rejects("calibrate.displacement_stiffness_schedule=[0.3, -1]",
                      "calibrate.displacement_stiffness_schedule"));
  EXPECT_TRUE(rejects("reconstruct.guided_min_projected=2", "reconstruct.guided_min_projected"));
  EXPECT_TRUE(rejects("fit.region_weights.nose=-1", "fit.region_weights.nose"));
  EXPECT_TRUE(rejects("report.heatmap_views=13", "report.heatmap_views"));
  EXPECT_FALSE(rejects("fit.tangential_weight=1.0", ""));

  FitOptions fit;
  fit.irls_delta = 0.0;
  EXPECT_THROW(fit.Check(), InputError);
  NonrigidOptions nonrigid;
  nonrigid.ray_weight = -1;
  EXPECT_THROW(nonrigid.Check(), InputError);
}

}  // namespace
}  // namespace headfit
