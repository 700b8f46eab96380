#include "evaluation/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "render/synth.h"
#include "render/test_head_model.h"

namespace headfit {
namespace {

// One tiny synthetic photo of `model` at alpha in dir/photos (for its
// truth.json and truth.obj).
void SynthesizeTruth(const HeadModel& model, const Eigen::VectorXd& alpha,
                     const std::filesystem::path& dir) {
  SynthOptions options;
  options.rig.width = 64;
  options.rig.height = 48;
  options.rig.views = 1;
  SynthesizePhotos(model, "memory:test-head", alpha, options, dir / "photos");
}

TEST(EvaluationTest, ReportsErrorsAndMissingOutputs) {
  const auto model = MakeTestHeadModel(24);
  const auto dir = testing::MakeTempDir("eval");
  const Eigen::VectorXd alpha = RandomAlpha(*model, 9, 0.2, 0.8);
  SynthesizeTruth(*model, alpha, dir);
  const auto truth = dir / "photos" / "truth.json";

  // Nothing run yet: every figure is null and each absence is named.
  Json result = EvaluateAgainstTruth(dir / "work", truth, *model);
  EXPECT_TRUE(result["param_mae"].is_null());
  EXPECT_TRUE(result["fitted_rmse"].is_null());
  EXPECT_TRUE(result["calibrated_rmse"].is_null());
  EXPECT_EQ(result["missing"].size(), 3u);

  // A fit that is off by 0.1 in "nose" and exact in "width".
  Eigen::VectorXd fitted = alpha;
  fitted[1] = alpha[1] + 0.1;
  std::filesystem::create_directories(dir / "work" / "fit");
  WriteJsonFile(dir / "work" / "fit" / "params.json",
                {{"params", {{"width", fitted[0]}, {"nose", fitted[1]}}}});
  WriteMesh(dir / "work" / "fit" / "fitted.obj", model->EvaluateMesh(fitted));
  result = EvaluateAgainstTruth(dir / "work", truth, *model);
  EXPECT_NEAR(result["param_mae"].get<double>(), 0.05, 1e-9);
  EXPECT_NEAR(result["param_max_err"].get<double>(), 0.1, 1e-9);
  EXPECT_EQ(result["fitted_method"], "per-vertex");
  const double rmse = result["fitted_rmse"].get<double>();
  EXPECT_GT(rmse, 0.0);
  EXPECT_NEAR(result["fitted_rmse_rel"].get<double>(), rmse / 200.0,
              1e-9);  // 2 x 100 mm
  // The nose moved: the face region carries the error, the back none.
  EXPECT_GT(result["regions"]["fitted"]["face"]["rmse"].get<double>(), rmse);
  // (The nose's Gaussian tail is negligible, not zero, behind the centre.)
  EXPECT_LT(result["regions"]["fitted"]["back"]["rmse"].get<double>(), 1e-3 * rmse);
  EXPECT_NEAR(result["fitted_rmse_rel_face"].get<double>(),
              result["regions"]["fitted"]["face"]["rmse"].get<double>() / 200.0, 1e-12);
  EXPECT_NEAR(result["regions"]["fitted"]["side"]["rmse_rel"].get<double>(),
              result["regions"]["fitted"]["side"]["rmse"].get<double>() / 200.0, 1e-12);
  EXPECT_TRUE(result["calibrated_rmse"].is_null());
  EXPECT_EQ(result["missing"].size(), 1u);
  EXPECT_FALSE(result.contains("param_mae_identifiable"));  // no identifiability given

  // The fit called "nose" not identifiable: the identifiable MAE leaves it out.
  WriteJsonFile(dir / "work" / "fit" / "params.json",
                {{"params", {{"width", fitted[0]}, {"nose", fitted[1]}}},
                 {"identifiability",
                  {{"width", {{"identifiable", true}}}, {"nose", {{"identifiable", false}}}}}});
  result = EvaluateAgainstTruth(dir / "work", truth, *model);
  EXPECT_NEAR(result["param_mae"].get<double>(), 0.05, 1e-9);
  EXPECT_NEAR(result["param_mae_identifiable"].get<double>(), 0.0, 1e-9);
  EXPECT_EQ(result["param_count_identifiable"].get<int>(), 1);
  EXPECT_EQ(result["params_not_identifiable"], Json::array({"nose"}));
  EXPECT_FALSE(result.contains("uncertainty_coverage"));  // no uncertainty given

  // Coverage: nose's 0.1 error lies within 2 x 0.06 but not 2 x 0.04; an
  // undetermined parameter (uncertainty null) covers anything.
  for (const double nose_uncertainty : {0.06, 0.04}) {
    WriteJsonFile(dir / "work" / "fit" / "params.json",
                  {{"params", {{"width", fitted[0]}, {"nose", fitted[1]}}},
                   {"identifiability",
                    {{"width", {{"uncertainty", nullptr}}},
                     {"nose", {{"uncertainty", nose_uncertainty}}}}}});
    result = EvaluateAgainstTruth(dir / "work", truth, *model);
    EXPECT_EQ(result["uncertainty_count"].get<int>(), 2);
    EXPECT_EQ(result["uncertainty_covered"].get<int>(), nose_uncertainty > 0.05 ? 2 : 1);
    EXPECT_NEAR(result["uncertainty_coverage"].get<double>(), nose_uncertainty > 0.05 ? 1.0 : 0.5,
                1e-12);
  }
  std::filesystem::remove_all(dir);
}

// Vertices slid along the surface (each onto the midpoint of one of its
// edges, which lies on the surface): far from their own truth vertex, on the
// truth's surface.
TEST(EvaluationTest, SurfaceFigureIgnoresSlidingAlongTheSurface) {
  const auto model = MakeTestHeadModel(24);
  const auto dir = testing::MakeTempDir("eval-slide");
  const Eigen::VectorXd alpha = RandomAlpha(*model, 4, 0.2, 0.8);
  SynthesizeTruth(*model, alpha, dir);
  Mesh slid = model->EvaluateMesh(alpha);
  const Mesh truth = slid;
  std::vector<int> neighbour(truth.num_vertices(), -1);
  for (int f = 0; f < truth.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) neighbour[truth.faces(f, k)] = truth.faces(f, (k + 1) % 3);
  }
  for (int v = 0; v < truth.num_vertices(); ++v) {
    if (neighbour[v] >= 0) {
      slid.vertices.row(v) = 0.5 * (truth.vertices.row(v) + truth.vertices.row(neighbour[v]));
    }
  }
  std::filesystem::create_directories(dir / "work" / "calibrate");
  WriteMesh(dir / "work" / "calibrate" / "calibrated.obj", slid);
  const Json result = EvaluateAgainstTruth(dir / "work", dir / "photos" / "truth.json", *model);
  ASSERT_TRUE(result["calibrated_rmse_rel_face"].is_number()) << result.dump(1);
  ASSERT_TRUE(result["calibrated_surface_rmse_rel_face"].is_number()) << result.dump(1);
  EXPECT_GT(result["calibrated_rmse_rel_face"].get<double>(), 1e-3);
  EXPECT_LT(result["calibrated_surface_rmse_rel_face"].get<double>(), 1e-9);
  EXPECT_LT(result["calibrated_surface_rmse_rel"].get<double>(), 1e-9);
  std::filesystem::remove_all(dir);
}

// C = the truth in another frame, with every fourth vertex either slid along
// the surface (to an edge midpoint) or lifted off it along its normal: the
// aligned figure drops the frame and tells the two apart.
TEST(EvaluationTest, AlignedFigureDropsTheFrameAndSplitsSlideFromLift) {
  const auto model = MakeTestHeadModel(24);
  const auto dir = testing::MakeTempDir("eval-aligned");
  const Eigen::VectorXd alpha = RandomAlpha(*model, 5, 0.2, 0.8);
  SynthesizeTruth(*model, alpha, dir);
  const Mesh truth = model->EvaluateMesh(alpha);
  std::vector<int> neighbour(truth.num_vertices(), -1);
  for (int f = 0; f < truth.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) neighbour[truth.faces(f, k)] = truth.faces(f, (k + 1) % 3);
  }
  const Vertices normals = VertexNormals(truth.vertices, truth.faces);
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d(1.0, 0.3, 0.1).normalized()).toRotationMatrix();
  const auto aligned_figures = [&](bool slide) {
    Mesh c = truth;
    for (int v = 0; v < c.num_vertices(); v += 4) {
      if (slide && neighbour[v] >= 0) {
        c.vertices.row(v) = 0.5 * (truth.vertices.row(v) + truth.vertices.row(neighbour[v]));
      } else if (!slide) {
        c.vertices.row(v) += 2.0 * normals.row(v);  // 1 % of the 200 mm height
      }
    }
    c.vertices =
        ((1.1 * c.vertices * rotation.transpose()).rowwise() + Eigen::RowVector3d(5, 0, 2)).eval();
    std::filesystem::create_directories(dir / "work" / "calibrate");
    WriteMesh(dir / "work" / "calibrate" / "calibrated.obj", c);
    const Json r = EvaluateAgainstTruth(dir / "work", dir / "photos" / "truth.json", *model);
    EXPECT_GT(r["calibrated_rmse_rel_face"].get<double>(), 0.02);  // the frame
    EXPECT_NEAR(std::hypot(r["calibrated_aligned_across_rmse_rel_face"].get<double>(),
                           r["calibrated_aligned_along_rmse_rel_face"].get<double>()),
                r["calibrated_aligned_rmse_rel_face"].get<double>(), 1e-12);
    return std::make_pair(r["calibrated_aligned_across_rmse_rel_face"].get<double>(),
                          r["calibrated_aligned_along_rmse_rel_face"].get<double>());
  };
  const auto [slid_across, slid_along] = aligned_figures(/*slide=*/true);
  EXPECT_GT(slid_along, 1e-3);
  EXPECT_LT(slid_across, 0.3 * slid_along) << slid_across << " " << slid_along;
  const auto [lifted_across, lifted_along] = aligned_figures(/*slide=*/false);
  // A quarter of the vertices 1 % off: about 0.5 % rms.
  EXPECT_GT(lifted_across, 0.003);
  EXPECT_LT(lifted_across, 0.006);
  EXPECT_LT(lifted_along, 0.3 * lifted_across) << lifted_across << " " << lifted_along;
  std::filesystem::remove_all(dir);
}

TEST(EvaluationTest, PosedFigurePlacesCByTheFitsPose) {
  const auto model = MakeTestHeadModel(24);
  const auto dir = testing::MakeTempDir("eval-posed");
  const Eigen::VectorXd alpha = RandomAlpha(*model, 6, 0.2, 0.8);
  SynthesizeTruth(*model, alpha, dir);
  // C = the truth in another frame; pose.json maps it back.
  const double scale = 1.05;
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.1, Eigen::Vector3d(0.2, 1.0, 0.3).normalized()).toRotationMatrix();
  const Eigen::Vector3d translation(0.5, -0.2, 0.1);
  Mesh calibrated = model->EvaluateMesh(alpha);
  calibrated.vertices =
      ((calibrated.vertices.rowwise() - translation.transpose()) * rotation / scale).eval();
  std::filesystem::create_directories(dir / "work" / "calibrate");
  std::filesystem::create_directories(dir / "work" / "fit");
  WriteMesh(dir / "work" / "calibrate" / "calibrated.obj", calibrated);
  Json rows = Json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({rotation(r, 0), rotation(r, 1), rotation(r, 2)});
  WriteJsonFile(dir / "work" / "fit" / "pose.json",
                {{"scale", scale},
                 {"rotation", rows},
                 {"translation", {translation[0], translation[1], translation[2]}}});
  const Json result = EvaluateAgainstTruth(dir / "work", dir / "photos" / "truth.json", *model);
  ASSERT_TRUE(result["calibrated_posed_rmse"].is_number()) << result.dump(1);
  EXPECT_GT(result["calibrated_rmse"].get<double>(), 1e-2);
  EXPECT_LT(result["calibrated_posed_rmse"].get<double>(), 1e-9);
  EXPECT_LT(result["calibrated_posed_rmse_rel_face"].get<double>(), 1e-9);
  // The aligned figure needs no pose: the frame is all that is wrong.
  EXPECT_LT(result["calibrated_aligned_rmse_rel_face"].get<double>(), 1e-9);
  // Any other mesh of the model's topology gets the same figures.
  Json extra;
  EvaluateMeshAgainstTruth(calibrated, "other", ReadMesh(dir / "photos" / "truth.obj"), *model,
                           &extra);
  EXPECT_NEAR(extra["other_rmse"].get<double>(), result["calibrated_rmse"].get<double>(), 1e-9);
  EXPECT_NEAR(extra["other_rmse_rel_face"].get<double>(),
              result["calibrated_rmse_rel_face"].get<double>(), 1e-9);
  EXPECT_TRUE(extra["regions"]["other"]["face"]["rmse"].is_number());

  // A damaged pose file is named.
  WriteJsonFile(dir / "work" / "fit" / "pose.json", {{"scale", 1.0}, {"rotation", {1, 2}}});
  try {
    EvaluateAgainstTruth(dir / "work", dir / "photos" / "truth.json", *model);
    ADD_FAILURE() << "damaged pose.json accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pose.json"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(EvaluationTest, PointToSurfaceDistanceForOtherTopologies) {
  // Truth: the unit square z = 0; query points at known heights above it.
  Mesh truth;
  truth.vertices.resize(4, 3);
  truth.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  truth.faces.resize(2, 3);
  truth.faces << 0, 1, 2, 0, 2, 3;
  Mesh query;
  query.vertices.resize(3, 3);
  query.vertices << 0.5, 0.5, 0.25, 0.2, 0.7, -0.5, 2.0, 0.5, 0.0;
  std::string method;
  const auto d = DistancesToTruth(query, truth, &method);
  EXPECT_EQ(method, "point-to-surface");
  EXPECT_NEAR(d[0], 0.25, 1e-12);
  EXPECT_NEAR(d[1], 0.5, 1e-12);
  EXPECT_NEAR(d[2], 1.0, 1e-12);
}

}  // namespace
}  // namespace headfit
