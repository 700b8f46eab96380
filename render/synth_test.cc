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

// SmallOptions with a 3-view ring, and that ring's middle (frontal) camera.
SynthOptions FrontalOptions(const Mesh& mesh, const ModelFrame& frame, PinholeCamera* camera) {
  SynthOptions options = SmallOptions();
  options.rig.views = 3;
  *camera = MakeRig(options.rig, mesh.vertices, frame)[1].camera;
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
    const RenderResult r = RenderHead(views[i].camera, mesh.vertices, mesh.faces, appearance,
                                      model->Frame(), options.render, static_cast<int>(i));
    const auto landmarks =
        ProjectLandmarks(model->Landmarks(), mesh.vertices, mesh.faces, views[i].camera, r.buffers,
                         options.visibility_tolerance);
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
      const double depth =
          (1 - ty) * ((1 - tx) * z[0][0] + tx * z[0][1]) + ty * ((1 - tx) * z[1][0] + tx * z[1][1]);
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
  for (const char* name :
       {"view_000.png", "view_005.png", "truth.json", "truth.obj", "intrinsics.json"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / "a" / name)) << name;
    EXPECT_EQ(Sha256OfFile(dir / "a" / name), Sha256OfFile(dir / "b" / name)) << name;
  }
  const Json truth = ReadJsonFile(dir / "a" / "truth.json");
  EXPECT_EQ(truth["model"], "memory:test-head");
  EXPECT_DOUBLE_EQ(truth["params"]["width"].get<double>(), alpha[0]);
  EXPECT_NEAR(truth["raw_values"]["nose"].get<double>(), model->Params()[1].ToRaw(alpha[1]), 1e-12);
  ASSERT_EQ(truth["views"].size(), 6u);
  const Json& view = truth["views"]["view_003.png"];
  EXPECT_EQ(view["landmarks"].size(), 68u);
  EXPECT_EQ(view["camera_from_world"].size(), 4u);
  const PinholeCamera camera = PinholeCamera::FromJson(view, "truth");
  const Mesh truth_mesh = ReadMesh(dir / "a" / "truth.obj");
  ASSERT_EQ(truth_mesh.num_vertices(), model->NumVertices());
  // The recorded landmark pixels are the projections of T(alpha*).
  const auto& b = model->Landmarks().bindings[30];
  const Eigen::Vector2d pixel = camera.ProjectCamera(
      camera.ToCamera(model->Landmarks().Position(b, truth_mesh.vertices, truth_mesh.faces)));
  const Json& lm = view["landmarks"][b.ibug_index - 1];
  EXPECT_NEAR(lm[0].get<double>(), pixel.x(), 1e-6);
  EXPECT_NEAR(lm[1].get<double>(), pixel.y(), 1e-6);
  const Json intrinsics = ReadJsonFile(dir / "a" / "intrinsics.json");
  EXPECT_NEAR(intrinsics["images"]["view_000.png"]["focal_mm"].get<double>(), 50.0, 1e-9);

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
  WriteJsonFile(
      dir / "rig.json",
      Json::array(
          {{{"name", "front.png"}, {"camera_from_world", MatrixToJson(pose)}, {"fx", 900.0}}}));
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

TEST(SynthTest, RenderPartsInFrontOfALandmarkHideIt) {
  const auto model = MakeTestHeadModel(32);
  const Mesh mesh = model->EvaluateMesh(model->NeutralAlpha());
  const HeadAppearance appearance(*model, {});
  PinholeCamera camera;
  const SynthOptions options = FrontalOptions(mesh, model->Frame(), &camera);
  const RenderResult plain =
      RenderHead(camera, mesh.vertices, mesh.faces, appearance, model->Frame(), options.render, 1);
  const auto before = ProjectLandmarks(model->Landmarks(), mesh.vertices, mesh.faces, camera,
                                       plain.buffers, options.visibility_tolerance);
  // A small eyeball 25 mm in front of the nose tip (landmark 31), on its
  // line of sight, hides it and nothing far from it (landmark 9, the chin).
  const LandmarkBinding* nose = nullptr;
  for (const LandmarkBinding& b : model->Landmarks().bindings) {
    if (b.ibug_index == 31) nose = &b;
  }
  ASSERT_NE(nose, nullptr);
  const Eigen::Vector3d tip = model->Landmarks().Position(*nose, mesh.vertices, mesh.faces);
  const Eigen::Vector3d toward = (camera.Center() - tip).normalized();
  const RenderPart blocker = MakeSpherePart(tip + 25.0 * toward, 5.0, toward, model->Frame().up);
  const RenderResult covered = RenderHead(camera, mesh.vertices, mesh.faces, appearance,
                                          model->Frame(), options.render, 1, {blocker});
  const auto after = ProjectLandmarks(model->Landmarks(), mesh.vertices, mesh.faces, camera,
                                      covered.buffers, options.visibility_tolerance);
  EXPECT_TRUE(before[30].visible);
  EXPECT_FALSE(after[30].visible) << "the part in front occludes the nose tip";
  EXPECT_TRUE(before[8].visible);
  EXPECT_TRUE(after[8].visible);
  // Same projections: only the visibility changed.
  EXPECT_EQ(before[30].pixel, after[30].pixel);
}

// The LAD head with its eyeballs, frontal: the pupils show through the eye
// openings, the eyeballs do not hide the lid landmarks, and without parts
// the same pixels show the inside of the head instead.
TEST(SynthTest, LadEyeballsFillTheEyeOpenings) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_eye.llm");
  const auto model = LoadModel(testing::SharedDataDir() / "lad" / "avatar_lad.xml");
  const Eigen::VectorXd alpha = model->NeutralAlpha();
  const Mesh mesh = model->EvaluateMesh(alpha);
  const std::vector<RenderPart> parts = model->RenderParts(alpha);
  ASSERT_EQ(parts.size(), 2u);
  const HeadAppearance appearance(*model, {});
  PinholeCamera camera;
  const SynthOptions options = FrontalOptions(mesh, model->Frame(), &camera);
  const RenderResult with = RenderHead(camera, mesh.vertices, mesh.faces, appearance,
                                       model->Frame(), options.render, 1, parts);
  const RenderResult without =
      RenderHead(camera, mesh.vertices, mesh.faces, appearance, model->Frame(), options.render, 1);
  EXPECT_EQ(with.head_face_count, mesh.faces.rows());
  for (const RenderPart& part : parts) {
    SCOPED_TRACE(part.name);
    Eigen::Index apex = 0;  // the cornea's centre: the pupil
    part.local.col(0).maxCoeff(&apex);
    const Eigen::Vector2d uv =
        camera.ProjectCamera(camera.ToCamera(part.vertices.row(apex).transpose()));
    const int x = static_cast<int>(std::lround(uv.x()));
    const int y = static_cast<int>(std::lround(uv.y()));
    EXPECT_GE(with.buffers.FaceAt(x, y), with.head_face_count) << "eyeball visible";
    const uint8_t* a = with.image.At(x, y);
    const uint8_t* b = without.image.At(x, y);
    EXPECT_LT(a[0] + a[1] + a[2], 3 * 45) << "the pupil is dark";
    EXPECT_GT(std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]), 60);
    // The eyeball covers a good part of the opening: count its pixels.
    int eyeball_pixels = 0;
    for (int dy = -12; dy <= 12; ++dy) {
      for (int dx = -12; dx <= 12; ++dx) {
        if (with.buffers.FaceAt(x + dx, y + dy) >= with.head_face_count) ++eyeball_pixels;
      }
    }
    EXPECT_GT(eyeball_pixels, 40);
  }
  const auto landmarks = ProjectLandmarks(model->Landmarks(), mesh.vertices, mesh.faces, camera,
                                          with.buffers, options.visibility_tolerance);
  // The eyeballs sit inside the lids: they hide no lid landmark that the
  // head alone shows (the few that the head itself hides from this camera
  // stay hidden).
  const auto plain = ProjectLandmarks(model->Landmarks(), mesh.vertices, mesh.faces, camera,
                                      without.buffers, options.visibility_tolerance);
  int visible = 0;
  for (int i = 37; i <= 48; ++i) {
    EXPECT_EQ(landmarks[i - 1].visible, plain[i - 1].visible) << "eye landmark " << i;
    visible += landmarks[i - 1].visible ? 1 : 0;
  }
  EXPECT_GE(visible, 8);
}

}  // namespace
}  // namespace headfit
