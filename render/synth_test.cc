#include "render/synth.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/testing.h"
#include "render/test_head_model.h"

namespace headfit {
namespace {

SynthOptions SmallOptions() {
  SynthOptions options;
  options.rig.width = 320;
  options.rig.height = 240;
  options.rig.views = 5;
  options.render.noise_sigma = 1.0;
  return options;
}

TEST(SynthTest, VisibleLandmarksLieOnTheRenderedSurface) {
  const auto model = MakeTestHeadModel(48);
  const Eigen::VectorXd alpha = RandomAlpha(*model, 3, 0.2, 0.8);
  const Mesh mesh = model->EvaluateMesh(alpha);
  const HeadAppearance appearance(*model, {});
  SynthOptions options = SmallOptions();
  const auto views = MakeRig(options.rig, mesh.vertices, model->Frame());
  ASSERT_EQ(views.size(), 5u);
  // The depth buffer, interpolated bilinearly between the four pixel
  // centres around a visible landmark, equals the landmark's camera-space
  // depth up to the surface's curvature over a pixel (< 0.1 mm here). A
  // half-pixel error in the projection would show as slope x 0.6 mm.
  // Landmarks beside an occluding contour or on grazing slopes (the four
  // depths spread by more than kMaxSpreadMm) say nothing and are skipped.
  constexpr double kDepthToleranceMm = 0.4;
  constexpr double kMaxSpreadMm = 2.5;
  int visible = 0, hidden = 0, checked = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    const RenderResult r =
        RenderHead(views[i].camera, mesh.vertices, mesh.faces, appearance,
                   model->Frame(), options.render, static_cast<int>(i));
    const auto landmarks = ProjectLandmarks(
        model->Landmarks(), mesh.vertices, mesh.faces, views[i].camera,
        r.buffers, options.visibility_tolerance);
    ASSERT_EQ(landmarks.size(), 68u);
    for (const auto& lm : landmarks) {
      ASSERT_TRUE(lm.bound);
      if (!lm.visible) {
        ++hidden;
        continue;
      }
      ++visible;
      const int x0 = static_cast<int>(std::floor(lm.pixel.x()));
      const int y0 = static_cast<int>(std::floor(lm.pixel.y()));
      const double tx = lm.pixel.x() - x0, ty = lm.pixel.y() - y0;
      double z[2][2];
      double lo = 1e300, hi = -1e300;
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          z[dy][dx] = r.buffers.DepthAt(x0 + dx, y0 + dy);
          lo = std::min(lo, z[dy][dx]);
          hi = std::max(hi, z[dy][dx]);
        }
      }
      const bool smooth = hi - lo < kMaxSpreadMm;
      if (!smooth) continue;
      ++checked;
      const double depth = (1 - ty) * ((1 - tx) * z[0][0] + tx * z[0][1]) +
                           ty * ((1 - tx) * z[1][0] + tx * z[1][1]);
      EXPECT_NEAR(depth, lm.depth, kDepthToleranceMm)
          << "view " << i << " landmark " << lm.ibug_index;
    }
    if (i == 2) {  // the frontal view sees every landmark
      for (const auto& lm : landmarks) EXPECT_TRUE(lm.visible) << lm.ibug_index;
    }
  }
  EXPECT_GT(visible, 250);
  EXPECT_GT(checked, 150);
  // At +-75 degrees the far jaw line is behind the head.
  EXPECT_GT(hidden, 5);
}

TEST(SynthTest, WritesTruthAndRegeneratesBitIdentically) {
  const auto model = MakeTestHeadModel(32);
  const Eigen::VectorXd alpha = RandomAlpha(*model, 5, 0.2, 0.8);
  const auto dir = testing::MakeTempDir("synth");
  SynthOptions options = SmallOptions();
  options.rig.rig = "dome";
  options.rig.views = 6;
  SynthesizePhotos(*model, "memory:test-head", alpha, options, dir / "a");
  SynthesizePhotos(*model, "memory:test-head", alpha, options, dir / "b");
  for (const char* name : {"view_000.png", "view_005.png", "truth.json",
                           "truth.obj", "intrinsics.json"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / "a" / name)) << name;
    EXPECT_EQ(Sha256OfFile(dir / "a" / name), Sha256OfFile(dir / "b" / name))
        << name;
  }
  const Json truth = ReadJsonFile(dir / "a" / "truth.json");
  EXPECT_EQ(truth["model"], "memory:test-head");
  EXPECT_DOUBLE_EQ(truth["params"]["width"].get<double>(), alpha[0]);
  EXPECT_NEAR(truth["raw_values"]["nose"].get<double>(),
              model->Params()[1].ToRaw(alpha[1]), 1e-12);
  ASSERT_EQ(truth["views"].size(), 6u);
  const Json& view = truth["views"]["view_003.png"];
  EXPECT_EQ(view["landmarks"].size(), 68u);
  EXPECT_EQ(view["camera_from_world"].size(), 4u);
  const PinholeCamera camera = PinholeCamera::FromJson(view, "truth");
  const Mesh truth_mesh = ReadMesh(dir / "a" / "truth.obj");
  ASSERT_EQ(truth_mesh.num_vertices(), model->NumVertices());
  // The recorded landmark pixels are the projections of T(alpha*).
  const auto& b = model->Landmarks().bindings[30];
  const Eigen::Vector2d pixel = camera.ProjectCamera(camera.ToCamera(
      model->Landmarks().Position(b, truth_mesh.vertices, truth_mesh.faces)));
  const Json& lm = view["landmarks"][b.ibug_index - 1];
  EXPECT_NEAR(lm[0].get<double>(), pixel.x(), 1e-6);
  EXPECT_NEAR(lm[1].get<double>(), pixel.y(), 1e-6);
  const Json intrinsics = ReadJsonFile(dir / "a" / "intrinsics.json");
  EXPECT_NEAR(intrinsics["images"]["view_000.png"]["focal_mm"].get<double>(),
              50.0, 1e-9);

  // A smaller rerun into the same folder removes the extra photos.
  options.rig.views = 2;
  SynthesizePhotos(*model, "memory:test-head", alpha, options, dir / "a");
  EXPECT_FALSE(std::filesystem::exists(dir / "a" / "view_005.png"));
  std::filesystem::remove_all(dir);
}

TEST(SynthTest, ParamsFileNamesUnknownParametersAndRanges) {
  const auto model = MakeTestHeadModel(16);
  const auto dir = testing::MakeTempDir("synth-params");
  WriteJsonFile(dir / "p.json", {{"params", {{"nose", 0.9}}}});
  const Eigen::VectorXd alpha = ReadParamsFile(dir / "p.json", *model);
  EXPECT_DOUBLE_EQ(alpha[1], 0.9);
  EXPECT_DOUBLE_EQ(alpha[0], model->NeutralAlpha()[0]);  // missing -> neutral
  WriteJsonFile(dir / "bad.json", {{"params", {{"chin", 0.5}}}});
  EXPECT_THROW(ReadParamsFile(dir / "bad.json", *model), InputError);
  WriteJsonFile(dir / "range.json", {{"params", {{"nose", 1.5}}}});
  EXPECT_THROW(ReadParamsFile(dir / "range.json", *model), InputError);
  std::filesystem::remove_all(dir);
}

TEST(SynthTest, RigFileCamerasAreUsedAsGiven) {
  const auto dir = testing::MakeTempDir("synth-rig");
  const Eigen::Matrix4d pose = LookAt({0, 0, 700}, {0, 0, 0}, {0, 1, 0});
  WriteJsonFile(dir / "rig.json",
                Json::array({{{"name", "front.png"},
                              {"camera_from_world", MatrixToJson(pose)},
                              {"fx", 900.0}}}));
  RigOptions options;
  options.rig = (dir / "rig.json").string();
  const auto views = LoadRigFile(options.rig, options);
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(views[0].name, "front.png");
  EXPECT_DOUBLE_EQ(views[0].camera.fx, 900.0);
  EXPECT_TRUE(views[0].camera.camera_from_world.isApprox(pose));
  WriteJsonFile(dir / "bad.json", Json::array({{{"fx", 900.0}}}));
  EXPECT_THROW(LoadRigFile((dir / "bad.json").string(), options), InputError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace headfit
