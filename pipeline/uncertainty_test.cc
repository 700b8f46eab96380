#include "pipeline/uncertainty.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "calibration/calibrate_test_scene.h"
#include "fitting/identifiability.h"
#include "pipeline/scene_model_testing.h"

namespace headfit {
namespace {

// A view of the scene with a silhouette: the truth's projected outline.
test_scene::Scene SceneWithSilhouettes() {
  test_scene::Scene scene = test_scene::MakeScene(/*deform=*/true, 3000, 11);
  scene.input.model_height = 210.0;
  const Vertices truth_world = scene.world_from_model.Apply(scene.truth_model.vertices);
  for (CalibrationView& view : scene.input.views) {
    // A disc around the head's projected centre stands in for a mask; the
    // test below only needs to see which pixels change.
    view.silhouette.assign(static_cast<size_t>(view.width) * view.height, 0);
    const Eigen::Vector2d centre = view.Project(truth_world.colwise().mean().transpose());
    for (int y = 0; y < view.height; ++y) {
      for (int x = 0; x < view.width; ++x) {
        if ((Eigen::Vector2d(x, y) - centre).norm() < 200) view.silhouette[y * view.width + x] = 1;
      }
    }
  }
  return scene;
}

TEST(ResynthesizedInputTest, TheSameHeadGivesTheSameData) {
  const test_scene::Scene scene = SceneWithSilhouettes();
  const Vertices world = scene.world_from_model.Apply(scene.truth_model.vertices);
  const CalibrationInput moved =
      ResynthesizedInput(scene.input, world, world, scene.truth_model.faces);
  EXPECT_EQ(moved.points, scene.input.points);
  ASSERT_EQ(moved.views.size(), scene.input.views.size());
  for (size_t v = 0; v < moved.views.size(); ++v) {
    EXPECT_EQ(moved.views[v].silhouette, scene.input.views[v].silhouette);
    for (size_t l = 0; l < moved.views[v].landmarks.size(); ++l) {
      EXPECT_EQ(moved.views[v].landmarks[l], scene.input.views[v].landmarks[l]);
    }
  }
  for (size_t l = 0; l < moved.landmarks3d.size(); ++l) {
    EXPECT_EQ(moved.landmarks3d[l], scene.input.landmarks3d[l]);
  }
}

// A head moved as a whole: the data near it move with it (their noise
// kept), the background stays, the 2D landmarks follow their points'
// projections, and the masks change only where the outline moved.
TEST(ResynthesizedInputTest, DataFollowTheHeadsDisplacement) {
  const test_scene::Scene scene = SceneWithSilhouettes();
  const Vertices world = scene.world_from_model.Apply(scene.truth_model.vertices);
  const double h = 210.0 * scene.world_from_model.scale;
  const Eigen::Vector3d shift(0.05 * h, -0.03 * h, 0.02 * h);
  const Vertices moved_world = world.rowwise() + shift.transpose();
  const CalibrationInput moved =
      ResynthesizedInput(scene.input, world, moved_world, scene.truth_model.faces);

  const SurfaceQuery surface(world, scene.truth_model.faces);
  int near = 0, far = 0;
  for (Eigen::Index j = 0; j < scene.input.points.cols(); ++j) {
    const Eigen::Vector3d delta = moved.points.col(j) - scene.input.points.col(j);
    if (surface.Closest(scene.input.points.col(j)).distance < 0.1 * h) {
      EXPECT_LT((delta - shift).norm(), 1e-9 * h) << j;
      ++near;
    } else if (surface.Closest(scene.input.points.col(j)).distance > 0.6 * h) {
      EXPECT_EQ(delta.norm(), 0.0) << j;
      ++far;
    }
  }
  EXPECT_GT(near, 2000);
  EXPECT_GT(far, 0);  // the scene's background wall
  for (size_t l = 0; l < moved.landmarks3d.size(); ++l) {
    ASSERT_TRUE(moved.landmarks3d[l]);
    EXPECT_LT((*moved.landmarks3d[l] - *scene.input.landmarks3d[l] - shift).norm(), 1e-9 * h);
  }
  const LandmarkMap& map = scene.input.landmark_map;
  for (size_t v = 0; v < moved.views.size(); ++v) {
    const CalibrationView& view = scene.input.views[v];
    const LandmarkBinding& binding = map.bindings[0];
    const Eigen::Vector3d on_head = map.Position(binding, world, scene.truth_model.faces);
    const Eigen::Vector2d expected = view.landmarks[0]->head<2>() +
                                     view.Project(on_head + shift) - view.Project(on_head);
    EXPECT_LT((moved.views[v].landmarks[0]->head<2>() - expected).norm(), 1e-9);
    int changed = 0;
    for (size_t p = 0; p < view.silhouette.size(); ++p) {
      changed += moved.views[v].silhouette[p] != view.silhouette[p];
    }
    EXPECT_GT(changed, 0) << v;
    EXPECT_LT(changed, static_cast<int>(view.silhouette.size() / 10)) << v;
  }
}

// The scene's data cover the front only. Parameter "back" moves only the
// back of the head, so the photos cannot fix it: the residual-based figure
// still calls it certain (C's back is O's, which the model fits exactly);
// the resampled one must not, while the two parameters the data see stay
// certain, and every parameter's error lies within 2 x its uncertainty.
TEST(ResampleUncertaintyTest, CoversTheErrorsAndFlagsWhatTheDataCannotSee) {
  test_scene::Scene scene = test_scene::MakeScene(/*deform=*/true, 3000, 11);
  scene.input.model_height = 210.0;
  const test_scene::SceneModel model(scene, /*with_back=*/true);
  // Any back fits the data, which never see it. This one is 0.2 from flat,
  // as far as the faces "like this one" lie (UncertaintyOptions::spread).
  const Eigen::Vector3d truth(0.5, 0.5, 0.7);
  CalibrateOptions calibrate;
  FitOptions fit;
  const CalibrationResult calibrated = Calibrate(scene.input, calibrate);
  FitResult result = FitModel(model, calibrated.calibrated.vertices, fit);
  const double noise_back = result.identifiability[2].uncertainty;
  ASSERT_GT(std::abs(result.alpha[2] - truth[2]), 0.1) << result.alpha.transpose();
  EXPECT_LT(2.0 * noise_back, std::abs(result.alpha[2] - truth[2]))
      << "the residual-based figure alone should miss the back's error";

  UncertaintyOptions options;
  const ResampledUncertainty resampled = ResampleUncertainty(
      model, scene.input, calibrated.world_from_model.Apply(calibrated.calibrated.vertices),
      calibrate, fit, nullptr, nullptr, result, options);
  ASSERT_FALSE(resampled.skipped) << *resampled.skipped;
  ASSERT_EQ(resampled.faces.size(), static_cast<size_t>(options.samples));
  EXPECT_GT(resampled.small_sample_factor, 1.0);
  // The method follows a change of what the data see, not of the back.
  ASSERT_EQ(resampled.response.size(), 3);
  EXPECT_GT(resampled.response[0], 0.8);
  EXPECT_LT(resampled.response[0], 1.2);
  EXPECT_LT(std::abs(resampled.response[2]), 0.5);
  CombineUncertainty(resampled.resampled, fit, &result.identifiability, &resampled.response);
  EXPECT_EQ(result.identifiability[2].response, resampled.response[2]);

  for (int p = 0; p < 3; ++p) {
    const ParamIdentifiability& id = result.identifiability[p];
    std::printf("%s at %.4f (truth %.2f) +- %.4f (noise %.4f)\n", model.Params()[p].name.c_str(),
                result.alpha[p], truth[p], id.uncertainty, id.uncertainty_noise);
    EXPECT_GE(id.uncertainty, id.uncertainty_noise);
  }
  // What the data see is recovered and called certain. (Whether 2u covers
  // a 0.01 error on this one face is a 95 % event, and the last digits
  // differ between compilers; coverage over many faces is the slow sweep
  // test's.)
  for (int p = 0; p < 2; ++p) {
    EXPECT_LT(std::abs(result.alpha[p] - truth[p]), 0.03) << model.Params()[p].name;
    EXPECT_LT(result.identifiability[p].uncertainty, 0.05) << model.Params()[p].name;
  }
  // What they do not see is not: its error lies within 2u.
  EXPECT_LE(std::abs(result.alpha[2] - truth[2]), 2.0 * result.identifiability[2].uncertainty);
  EXPECT_GT(result.identifiability[2].uncertainty, 0.5 * options.spread);
  EXPECT_TRUE(result.identifiability[2].HasFlag("weak"));
  EXPECT_FALSE(result.identifiability[2].identifiable);

  const nlohmann::json json = UncertaintyJson(resampled, model, options);
  EXPECT_EQ(json["format"], "headfit-uncertainty/1");
  EXPECT_EQ(json["faces"].size(), resampled.faces.size());
  EXPECT_EQ(json["resampled"].size(), 3u);
}

TEST(ResampleUncertaintyTest, NoSamplesIsSkipped) {
  test_scene::Scene scene = test_scene::MakeScene(/*deform=*/true, 500, 3);
  const test_scene::SceneModel model(scene);
  UncertaintyOptions options;
  options.samples = 0;
  FitResult result;
  result.alpha = Eigen::VectorXd::Constant(2, 0.5);
  const ResampledUncertainty resampled =
      ResampleUncertainty(model, scene.input, scene.base.vertices, CalibrateOptions(),
                          FitOptions(), nullptr, nullptr, result, options);
  ASSERT_TRUE(resampled.skipped);
  EXPECT_EQ(*resampled.skipped, "fit.uncertainty_samples is 0");
  EXPECT_TRUE(resampled.faces.empty());
}

}  // namespace
}  // namespace headfit
