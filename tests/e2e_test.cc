// The synthetic-photo regression suite: `headfit synth` renders a model at a
// random alpha*, `headfit run` goes from the photos to parameters, and
// `headfit eval` compares with the ground truth.
//
// Bounds (issue 8): without image noise param_mae <= 0.03 and
// fitted_rmse_rel <= 0.5 % of the head height; with noise (sigma = 4 grey
// levels) the looser bounds param_mae <= 0.05 and fitted_rmse_rel <= 1 %.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>
#include <vector>
#include <string>

#include "core/config.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::RunHeadfit;

struct E2eCase {
  std::string name;
  std::string model;  // relative to the repository, or "lad"
  int seed = 1;
  std::string synth_flags;
  double max_param_mae = 0.03;
  double max_fitted_rmse_rel = 0.005;
  // Issue 7: C against truth.obj on the face region, relative to the head
  // height (the whole-mesh figure is printed, not asserted: the back of the
  // head is seen by no photo of a frontal ring).
  double max_calibrated_rmse_rel = 0.005;
  // false: no .pts files beside the photos, so the landmarks stage detects
  // the landmarks (dlib), as for real photos.
  bool annotations = true;
  // The face of the fit's refinement (fit/refined.obj; with annotations).
  double max_refined_rmse_rel = 0.005;
};

std::string ModelPath(const std::string& model) {
  if (model == "lad") return (testing::SharedDataDir() / "lad" / "avatar_lad.xml").string();
  return (testing::SourceDir() / model).string();
}

void RunCase(const E2eCase& c) {
  const fs::path root = testing::MakeTempDir("e2e-" + c.name);
  const fs::path photos = root / "photos";
  const fs::path work = root / "work";
  const std::string model = ModelPath(c.model);
  const auto synth = RunHeadfit("synth --model '" + model + "' -o '" + photos.string() + "' " +
                                (c.annotations ? "--annotations " : "") + "--random " +
                                std::to_string(c.seed) + " " + c.synth_flags);
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const auto run = RunHeadfit("run '" + photos.string() + "' -o '" + work.string() + "' --model '" +
                              model + "'");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Json landmarks = ReadJsonFile(work / "landmarks" / "landmarks.json");
  for (const auto& [name, photo] : landmarks["images"].items()) {
    EXPECT_EQ(photo.value("backend", ""), c.annotations ? "file" : "dlib") << name;
  }
  const auto eval = RunHeadfit("eval '" + work.string() + "' --truth '" +
                               (photos / "truth.json").string() + "' --oracle");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const Json result = ReadJsonFile(work / "eval.json");
  ASSERT_TRUE(result["param_mae"].is_number()) << result.dump(2);
  ASSERT_TRUE(result["fitted_rmse_rel"].is_number()) << result.dump(2);
  const double mae = result["param_mae"].get<double>();
  const double rmse_rel = result["fitted_rmse_rel"].get<double>();
  std::printf(
      "[%s] param_mae %.4f  param_mae_identifiable %s  param_max_err %.4f  "
      "fitted_rmse_rel %.5f  calibrated_rmse_rel %s  calibrated_rmse_rel_face %s  "
      "calibrated_aligned_rmse_rel_face %s  oracle_rmse_rel_face %s  refined_rmse_rel_face %s\n",
      c.name.c_str(), mae, result.value("param_mae_identifiable", Json()).dump().c_str(),
      result.value("param_max_err", -1.0), rmse_rel, result["calibrated_rmse_rel"].dump().c_str(),
      result["calibrated_rmse_rel_face"].dump().c_str(),
      result.value("calibrated_aligned_rmse_rel_face", Json()).dump().c_str(),
      result.value("oracle_rmse_rel_face", Json()).dump().c_str(),
      result.value("refined_rmse_rel_face", Json()).dump().c_str());
  EXPECT_LE(mae, c.max_param_mae) << result.dump(2);
  EXPECT_LE(rmse_rel, c.max_fitted_rmse_rel) << result.dump(2);
  ASSERT_TRUE(result["calibrated_rmse_rel_face"].is_number()) << result.dump(2);
  EXPECT_LE(result["calibrated_rmse_rel_face"].get<double>(), c.max_calibrated_rmse_rel)
      << result.dump(2);
  // The refinement (fit.refine_*) runs with exact landmarks only; its
  // registration from T(alpha) places the face's vertices where the model
  // does, which model-free C cannot.
  const Json refine = ReadJsonFile(work / "fit" / "refine.json");
  // The refinement's options as this workspace ran them.
  const Config config = Config::FromYamlText(ReadFileToString(work / "config.yaml"), "config.yaml");
  const double min_trust = config.GetDouble("fit.refine_min_landmark_trust");
  if (c.annotations) {
    EXPECT_TRUE(refine["skipped"].is_null()) << refine["skipped"];
    // Rounds go on while T(alpha) still moves by more than
    // fit.refine_tolerance, up to fit.refine_rounds.
    const double tolerance = config.GetDouble("fit.refine_tolerance");
    const size_t max_rounds = static_cast<size_t>(config.GetInt("fit.refine_rounds"));
    const Json& rounds = refine["rounds"];
    ASSERT_GE(rounds.size(), 2u);
    ASSERT_LE(rounds.size(), max_rounds + 1);
    for (size_t r = 1; r + 1 < rounds.size(); ++r) {
      EXPECT_GT(rounds[r]["fitted_rms_change_rel_height"].get<double>(), tolerance) << r;
    }
    if (rounds.size() < max_rounds + 1) {
      EXPECT_LE(rounds.back()["fitted_rms_change_rel_height"].get<double>(), tolerance);
    }
    EXPECT_GT(refine["landmark_trust"].get<double>(), min_trust);
    ASSERT_TRUE(result["refined_rmse_rel_face"].is_number()) << result.dump(2);
    EXPECT_LT(result["refined_rmse_rel_face"].get<double>(),
              result["calibrated_rmse_rel_face"].get<double>());
    EXPECT_LE(result["refined_rmse_rel_face"].get<double>(), c.max_refined_rmse_rel);
  } else {
    EXPECT_LT(refine["landmark_trust"].get<double>(), min_trust);
    EXPECT_NE(refine["skipped"].get<std::string>().find("landmark trust"), std::string::npos);
    EXPECT_EQ(refine["rounds"].size(), 1u);
    EXPECT_FALSE(fs::exists(work / "fit" / "refined.obj"));
  }
  // The uncertainty by resampling ran (fit/uncertainty.json) and never
  // claims less than the residual-based figure; the report draws it.
  const Json uncertainty = ReadJsonFile(work / "fit" / "uncertainty.json");
  EXPECT_TRUE(uncertainty["skipped"].is_null()) << uncertainty["skipped"];
  EXPECT_EQ(uncertainty["faces"].size(), static_cast<size_t>(config.GetInt("fit.uncertainty_samples")));
  const Json params = ReadJsonFile(work / "fit" / "params.json");
  for (const auto& [name, id] : params["identifiability"].items()) {
    if (!id["uncertainty"].is_number() || !id.contains("uncertainty_noise")) continue;
    EXPECT_GE(id["uncertainty"].get<double>(), id["uncertainty_noise"].get<double>()) << name;
  }
  std::printf("[%s] uncertainty_coverage %s\n", c.name.c_str(),
              result.value("uncertainty_coverage", Json()).dump().c_str());
  // Exact landmarks become tracks of the structure from motion (their median
  // reprojection error is under reconstruct.landmark_tracks_max_error_px);
  // a detector's are left out of it.
  const Json reconstruct = ReadJsonFile(work / "reconstruct" / "manifest.json");
  const Json& tracks = reconstruct["summary"]["landmark_tracks"];
  EXPECT_EQ(tracks["used"], c.annotations) << tracks.dump();
  if (c.annotations) {
    // Their own points are calibrate's 3D landmarks already: left out of
    // points.ply (all of them unless COLMAP merged one into a SIFT track).
    EXPECT_GT(tracks["landmark_only_points_dropped"].get<int>(), 0) << tracks.dump();
    EXPECT_LE(tracks["landmark_only_points_dropped"].get<int>(), tracks["tracks"].get<int>());
  }
  // The oracle (O deformed onto the truth itself, in the truth's frame) is
  // the floor of C's per-vertex error: no photo set gives C more than it.
  ASSERT_TRUE(result["oracle_rmse_rel_face"].is_number()) << result.dump(2);
  EXPECT_LT(result["oracle_rmse_rel_face"].get<double>(),
            result["calibrated_rmse_rel_face"].get<double>());
  EXPECT_TRUE(fs::exists(work / "oracle_calibrated.obj"));
  // The report shows the fitted model over every registered photo, and says
  // whether the refinement ran.
  ASSERT_TRUE(fs::exists(work / "report" / "index.html"));
  const std::string html = ReadFileToString(work / "report" / "index.html");
  EXPECT_NE(html.find(c.annotations ? "<p>Refinement: " : "<p>Refinement not run: landmark trust"),
            std::string::npos);
  EXPECT_NE(html.find(c.annotations ? "the landmarks were tracks of it"
                                    : "the landmarks were not used as tracks: median"),
            std::string::npos);
  // Quality without ground truth (report/quality.json, the run's last
  // line): the fitted model's landmarks against the photos'.
  const Json quality = ReadJsonFile(work / "report" / "quality.json");
  std::printf("[%s] %s\n", c.name.c_str(), quality["verdict_line"].get<std::string>().c_str());
  EXPECT_NE(run.output.find("quality: " + quality["verdict_line"].get<std::string>()),
            std::string::npos);
  ASSERT_TRUE(quality["inner_median_px"].is_number()) << quality.dump(2);
  ASSERT_TRUE(quality["silhouette_iou_median"].is_number()) << quality.dump(2);
  EXPECT_GE(quality["silhouette_iou_median"].get<double>(), 0.9) << quality.dump(2);
  if (c.annotations) {
    // Sample model 0.005 of the eye distance (0.6 px); LAD 0.024-0.035, whose
    // fitted T(alpha) is 0.4 % of the head height off the truth.
    EXPECT_LE(quality["inner_median_rel"].get<double>(), 0.05) << quality.dump(2);
    EXPECT_NE(quality["verdict"], "poor") << quality.dump(2);
  }
  EXPECT_NE(html.find("Quality without ground truth"), std::string::npos);
  const Json cameras = ReadJsonFile(work / "reconstruct" / "cameras.json");
  // Renders of one virtual camera: one shared camera, chosen by auto.
  EXPECT_EQ(cameras["camera_sharing"]["option"], "auto");
  EXPECT_EQ(cameras["camera_sharing"]["single_camera"], true) << cameras["camera_sharing"];
  int registered = 0;
  for (const auto& [name, camera] : cameras["images"].items()) {
    if (!camera.value("registered", false)) continue;
    ++registered;
    const fs::path overlay = work / "report" / (fs::path(name).stem().string() + "_fitted.jpg");
    EXPECT_TRUE(fs::exists(overlay)) << overlay;
  }
  EXPECT_GT(registered, 0);
}

// The default run's end-to-end case: the sample model, a 12-view ring.
TEST(E2eTest, SampleModelRing) {
  // Regression bound at twice the measured level: param_mae 0.025 / 0.023 /
  // 0.024 in three runs since the landmarks are tracks of the structure from
  // motion (reconstruct.landmark_tracks_max_error_px; 0.036-0.041 in the
  // last release, whose bound was 0.1), fitted_rmse_rel 0.07 %, C 0.30 % and
  // the refined mesh 0.13 % on the face. COLMAP's matching differs run to
  // run; the slow suite asserts the issue-8 target 0.03 on its cases.
  RunCase({"sample-ring", "sample_data/model", 11, "--views 12 --rig ring --size 800x600", 0.05,
           0.005});
}

// Detected landmarks, the real photos' case: dlib's landmarks on the
// rendered head lie 2-3 px from where the views agree (0.15-0.44 px for the
// renderer's exact ones), and their bias is the same in every view, so the
// calibrate stage gives their terms no weight (calibrate.landmark_noise_px)
// and C comes from the points and the outline.
TEST(E2eTest, SampleModelDetectedLandmarks) {
  // Regression bound: measured param_mae 0.099-0.109 in three runs (0.095-
  // 0.101 at fit.tangential_weight 0.05; 0.095 / 0.101 / 0.107 in this
  // release, whose landmark tracks skip these landmarks: 2-3 px), fitted_rmse_rel
  // 0.18 %, C 0.45-0.46 % on the face; 7 of the 12 views have no dlib face and take their
  // neighbours' face box. With the landmark terms weighted as before (rays 20
  // x exp(-(e / 1 px)^2), the 3D landmarks at 1): 0.195, 0.39 %, 0.80 %.
  RunCase({"sample-detected", "sample_data/model", 12, "--views 12 --rig ring --size 800x600", 0.15,
           0.005, 0.006, /*annotations=*/false});
}

// Quality without ground truth, leave one view out: on six views every fold
// runs and the spread it reports covers the folds' parameters.
TEST(E2eTest, LeaveOneViewOut) {
  const fs::path root = testing::MakeTempDir("e2e-loo");
  const std::string model = ModelPath("sample_data/model");
  const auto synth = RunHeadfit("synth --model '" + model + "' -o '" + (root / "photos").string() +
                                "' --size 640x480 --views 6 --annotations --random 3 -q");
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const std::string work = (root / "work").string();
  const auto run = RunHeadfit("run '" + (root / "photos").string() + "' -o '" + work + "' -q");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto eval = RunHeadfit("eval '" + work + "' --loo -q");
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const Json quality = ReadJsonFile(root / "work" / "eval.json")["quality"];
  const Json& loo = quality["leave_one_view_out"];
  const Json cameras = ReadJsonFile(root / "work" / "reconstruct" / "cameras.json");
  ASSERT_EQ(loo["folds"].size(), cameras["num_registered"].get<size_t>()) << loo.dump(2);
  ASSERT_GE(loo["folds"].size(), 4u) << loo.dump(2);
  const Json full = ReadJsonFile(root / "work" / "fit" / "params.json")["params"];
  double largest_change = 0;
  for (const Json& fold : loo["folds"]) {
    ASSERT_FALSE(fold.contains("error")) << fold.dump();
    largest_change = std::max(largest_change, fold["largest_change"].get<double>());
  }
  // The spread covers every fold's move from the full fit, and it moves:
  // six views do not pin every parameter to the last digit.
  EXPECT_GE(loo["largest_spread"].get<double>(), largest_change);
  EXPECT_GT(largest_change, 0.0);
  EXPECT_EQ(loo["spread"].size(), full.size());
  EXPECT_NE(quality["verdict_line"].get<std::string>().find("leaving one view out"),
            std::string::npos);
  EXPECT_NE(eval.output.find("parameters stable to"), std::string::npos) << eval.output;
  EXPECT_FALSE(fs::exists(root / "work" / "eval_loo.tmp"));
}

// Issue 29's seed sweep at N = 3 (bench/seed_sweep.py runs the full one):
// fresh faces per model, seeds drawn at run time and printed so that no
// bound can be tuned to them, 12-view ring, exact landmarks.
TEST(SeedSweepSlowTest, FreshFacesPerModel) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  struct Bounds {
    std::string model;
    // The sweep's measured level (six faces: sample median 0.013, worst
    // 0.016; LAD 0.023, 0.034), with room for three random faces' median.
    double median, worst;
  };
  std::random_device entropy;
  for (const Bounds& bounds : {Bounds{"sample_data/model", 0.025, 0.04}, Bounds{"lad", 0.03, 0.045}}) {
    std::vector<double> maes;
    int covered = 0, pairs = 0;
    for (int face = 0; face < 3; ++face) {
      const unsigned seed = entropy() % 2000000000u + 1000u;
      std::printf("[sweep] %s seed %u\n", bounds.model.c_str(), seed);
      const fs::path root = testing::MakeTempDir("sweep-" + std::to_string(seed));
      const std::string model = ModelPath(bounds.model);
      const auto synth = RunHeadfit("synth --model '" + model + "' -o '" + (root / "photos").string() +
                                    "' --annotations --views 12 --random " + std::to_string(seed) + " -q");
      ASSERT_EQ(synth.exit_code, 0) << synth.output;
      const std::string work = (root / "work").string();
      const auto run = RunHeadfit("run '" + (root / "photos").string() + "' -o '" + work +
                                  "' --model '" + model + "' -q");
      ASSERT_EQ(run.exit_code, 0) << "seed " << seed << ": " << run.output;
      const auto eval = RunHeadfit("eval '" + work + "' --truth '" +
                                   (root / "photos" / "truth.json").string() + "' -q");
      ASSERT_EQ(eval.exit_code, 0) << eval.output;
      const Json result = ReadJsonFile(root / "work" / "eval.json");
      maes.push_back(result["param_mae"].get<double>());
      covered += result["uncertainty_covered"].get<int>();
      pairs += result["uncertainty_count"].get<int>();
      std::printf("[sweep] %s seed %u param_mae %.4f coverage %d of %d\n", bounds.model.c_str(),
                  seed, maes.back(), result["uncertainty_covered"].get<int>(),
                  result["uncertainty_count"].get<int>());
    }
    std::sort(maes.begin(), maes.end());
    EXPECT_LE(maes[1], bounds.median) << bounds.model;
    EXPECT_LE(maes[2], bounds.worst) << bounds.model;
    // Issue 29's target: |error| <= 2 uncertainty for 90 % of the pairs.
    EXPECT_GE(covered, 0.9 * pairs) << bounds.model << ": " << covered << " of " << pairs;
  }
}

class E2eSlowTest : public ::testing::TestWithParam<E2eCase> {};

TEST_P(E2eSlowTest, RecoversParameters) {
  if (GetParam().model == "lad") HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  RunCase(GetParam());
}

INSTANTIATE_TEST_SUITE_P(
    Suite, E2eSlowTest,
    ::testing::Values(E2eCase{"sample_ring_seed2", "sample_data/model", 2, "--views 12 --rig ring"},
                      E2eCase{"sample_dome", "sample_data/model", 3, "--views 15 --rig dome"},
                      E2eCase{"sample_few_views", "sample_data/model", 4, "--views 6 --rig ring"},
                      E2eCase{"sample_noise", "sample_data/model", 5,
                              "--views 12 --rig ring --noise 4", 0.05, 0.01, 0.01},
                      // Issue 7's C bound (0.5 %, 1 % with noise) is blocked on LAD:
                      // O deformed by this registration onto the truth itself is still
                      // 1.8-2.4 % off per vertex on the face (`headfit eval --oracle`,
                      // calibration/README.md). Model-free C is asserted at its measured
                      // level (3.2 / 3.1 %, two runs each), the refined mesh at 0.5 %.
                      E2eCase{"lad_ring", "lad", 6, "--views 12 --rig ring", 0.03, 0.005, 0.035},
                      E2eCase{"lad_noise", "lad", 7, "--views 12 --rig ring --noise 4", 0.05, 0.01,
                              0.035}),
    [](const ::testing::TestParamInfo<E2eCase>& info) { return info.param.name; });

}  // namespace
}  // namespace headfit
