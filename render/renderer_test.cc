#include "render/renderer.h"

#include <gtest/gtest.h>

#include "core/testing.h"
#include "render/rig.h"
#include "render/test_head_model.h"

namespace headfit {
namespace {

struct Scene {
  std::unique_ptr<HeadModel> model = MakeTestHeadModel(32);
  Vertices vertices = model->Evaluate(model->NeutralAlpha());
  HeadAppearance appearance{*model, AppearanceOptions{}};
  RigOptions rig;
  Scene() {
    rig.width = 200;
    rig.height = 150;
    rig.views = 3;
  }
};

TEST(RendererTest, SameSeedGivesIdenticalImagesAndBuffers) {
  Scene scene;
  const auto views = MakeRig(scene.rig, scene.vertices, scene.model->Frame());
  RenderOptions options;
  options.noise_sigma = 2.0;
  options.seed = 11;
  const RenderResult a = RenderHead(views[1].camera, scene.vertices, scene.model->GetFaces(),
                                    scene.appearance, scene.model->Frame(), options, 1);
  options.threads = 1;  // threads must not matter either
  const RenderResult b = RenderHead(views[1].camera, scene.vertices, scene.model->GetFaces(),
                                    scene.appearance, scene.model->Frame(), options, 1);
  EXPECT_EQ(a.image.rgb, b.image.rgb);
  EXPECT_EQ(a.buffers.depth, b.buffers.depth);
  options.seed = 12;
  const RenderResult c = RenderHead(views[1].camera, scene.vertices, scene.model->GetFaces(),
                                    scene.appearance, scene.model->Frame(), options, 1);
  EXPECT_NE(a.image.rgb, c.image.rgb);
}

TEST(RendererTest, HeadFillsTheConfiguredShareOfTheImageHeight) {
  Scene scene;
  scene.rig.views = 1;
  const auto views = MakeRig(scene.rig, scene.vertices, scene.model->Frame());
  RenderOptions options;
  options.supersample = 1;
  const RenderResult r = RenderHead(views[0].camera, scene.vertices, scene.model->GetFaces(),
                                    scene.appearance, scene.model->Frame(), options, 0);
  int top = r.buffers.height, bottom = -1;
  for (int y = 0; y < r.buffers.height; ++y) {
    for (int x = 0; x < r.buffers.width; ++x) {
      if (r.buffers.Covered(x, y)) {
        top = std::min(top, y);
        bottom = std::max(bottom, y);
      }
    }
  }
  const double share = (bottom - top + 1.0) / r.buffers.height;
  // fill = 0.65 at the centre; the near side is a little larger.
  EXPECT_GT(share, 0.55);
  EXPECT_LT(share, 0.80);
}

TEST(RendererTest, EyesAreDarkerThanCheeksAndTextureHasDetail) {
  Scene scene;
  ASSERT_TRUE(scene.appearance.has_eyes());
  ASSERT_TRUE(scene.appearance.has_lips());
  const LandmarkMap& lm = scene.model->Landmarks();
  auto landmark = [&](int ibug) {
    for (const auto& b : lm.bindings) {
      if (b.ibug_index == ibug) return lm.Position(b, scene.vertices, scene.model->GetFaces());
    }
    return Eigen::Vector3d(Eigen::Vector3d::Zero());
  };
  // Pupil: centre of the eye outline 37-42 (iris/pupil are dark).
  Eigen::Vector3d eye = Eigen::Vector3d::Zero();
  for (int i = 37; i <= 42; ++i) eye += landmark(i) / 6.0;
  const Eigen::Vector3d pupil = scene.appearance.Albedo(eye);
  const Eigen::Vector3d sclera = scene.appearance.Albedo(0.75 * landmark(37) + 0.25 * eye);
  const Eigen::Vector3d cheek = scene.appearance.Albedo(0.5 * (landmark(3) + landmark(32)));
  EXPECT_LT(pupil.sum(), 0.2 * cheek.sum());
  EXPECT_GT(sclera.sum(), pupil.sum() * 5);
  // Skin varies at the millimetre scale (what SIFT locks onto).
  double lo = 1e9, hi = -1e9;
  const Eigen::Vector3d forehead = 0.5 * (landmark(20) + landmark(25)) + Eigen::Vector3d(0, 15, 0);
  for (int i = 0; i < 40; ++i) {
    const double value = scene.appearance.Albedo(forehead + Eigen::Vector3d(0.5 * i, 0, 0)).sum();
    lo = std::min(lo, value);
    hi = std::max(hi, value);
  }
  EXPECT_GT(hi - lo, 0.08);
}

TEST(RendererTest, TextureMovesWithTheSurface) {
  // The same surface point (same base position) has the same albedo for
  // any alpha, because the albedo is a function of the base position only;
  // check it through rendering: a point seen in two shapes keeps its colour.
  Scene scene;
  Eigen::VectorXd alpha = scene.model->NeutralAlpha();
  alpha[0] = 0.9;
  const Vertices wide = scene.model->Evaluate(alpha);
  scene.rig.views = 1;
  scene.rig.width = 400;
  scene.rig.height = 300;
  const auto views = MakeRig(scene.rig, scene.vertices, scene.model->Frame());
  RenderOptions options;
  options.supersample = 1;
  const RenderResult neutral = RenderHead(views[0].camera, scene.vertices, scene.model->GetFaces(),
                                          scene.appearance, scene.model->Frame(), options, 0);
  const RenderResult widened = RenderHead(views[0].camera, wide, scene.model->GetFaces(),
                                          scene.appearance, scene.model->Frame(), options, 0);
  // Vertex 0 is the top of the head in both shapes; compare base positions
  // interpolated at its projections.
  const Faces& faces = scene.model->GetFaces();
  const Vertices normals = VertexNormals(scene.vertices, faces);
  int compared = 0;
  for (int v = 0; v < scene.vertices.rows(); v += 7) {
    const Eigen::Vector3d p0 = views[0].camera.ToCamera(scene.vertices.row(v).transpose());
    const Eigen::Vector3d p1 = views[0].camera.ToCamera(wide.row(v).transpose());
    const Eigen::Vector2d u0 = views[0].camera.ProjectCamera(p0),
                          u1 = views[0].camera.ProjectCamera(p1);
    const int x0 = std::lround(u0.x()), y0 = std::lround(u0.y());
    const int x1 = std::lround(u1.x()), y1 = std::lround(u1.y());
    if (!neutral.image.Contains(x0, y0) || !widened.image.Contains(x1, y1)) continue;
    if (!neutral.buffers.Covered(x0, y0) || !widened.buffers.Covered(x1, y1)) continue;
    if (std::abs(neutral.buffers.DepthAt(x0, y0) - p0.z()) > 3.0) continue;  // occluded
    if (std::abs(widened.buffers.DepthAt(x1, y1) - p1.z()) > 3.0) continue;
    const Eigen::Vector3d b0 = InterpolateAt(neutral.buffers, faces, scene.vertices, x0, y0);
    const Eigen::Vector3d b1 = InterpolateAt(widened.buffers, faces, scene.vertices, x1, y1);
    // Both pixels see (nearly) the same base point: within two pixels'
    // footprint on the surface (rounding to pixel centres in two shapes);
    // grazing points, whose footprint is long, are left out.
    const Eigen::Vector3d to_eye =
        (views[0].camera.Center() - scene.vertices.row(v).transpose()).normalized();
    const double facing = normals.row(v).dot(to_eye);
    if (facing < 0.5) continue;
    const double footprint = p0.z() / views[0].camera.fx / facing;
    EXPECT_LT((b0 - b1).norm(), 2.0 * footprint) << "vertex " << v;
    ++compared;
  }
  EXPECT_GT(compared, 20);
}

// The pixel nearest to a world point.
Eigen::Vector2i PixelOf(const PinholeCamera& camera, const Eigen::Vector3d& p) {
  const Eigen::Vector2d uv = camera.ProjectCamera(camera.ToCamera(p));
  return {static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y()))};
}

int Luma(const Image& image, const Eigen::Vector2i& p) {
  const uint8_t* c = image.At(p.x(), p.y());
  return (c[0] + c[1] + c[2]) / 3;
}

TEST(RendererTest, PartsShareTheZBufferAndShowTheEyeball) {
  Scene scene;
  const auto views = MakeRig(scene.rig, scene.vertices, scene.model->Frame());
  const PinholeCamera& camera = views[1].camera;  // frontal
  const Faces& faces = scene.model->GetFaces();
  const ModelFrame& frame = scene.model->Frame();
  RenderOptions options;
  const RenderResult head =
      RenderHead(camera, scene.vertices, faces, scene.appearance, frame, options, 1);
  EXPECT_EQ(head.head_face_count, faces.rows());
  // An eyeball well in front of the head, looking at the camera.
  const Eigen::Vector3d centroid = scene.vertices.colwise().mean().transpose();
  const Eigen::Vector3d toward = (camera.Center() - centroid).normalized();
  const double front =
      (scene.vertices.rowwise() - centroid.transpose()).rowwise().norm().maxCoeff();
  const Eigen::Vector3d centre = centroid + (front + 50.0) * toward;
  const double radius = 40.0;  // the pupil (6.5 degrees) spans ~5 pixels
  const RenderPart eye = MakeSpherePart(centre, radius, toward, frame.up);
  const RenderResult both =
      RenderHead(camera, scene.vertices, faces, scene.appearance, frame, options, 1, {eye});
  EXPECT_EQ(both.head_face_count, faces.rows());
  const Eigen::Vector2i pupil = PixelOf(camera, centre + radius * toward);
  ASSERT_TRUE(head.buffers.Covered(pupil.x(), pupil.y()));
  EXPECT_GE(both.buffers.FaceAt(pupil.x(), pupil.y()), faces.rows());
  EXPECT_LT(both.buffers.DepthAt(pupil.x(), pupil.y()),
            head.buffers.DepthAt(pupil.x(), pupil.y()) - 20.0);
  EXPECT_LT(Luma(both.image, pupil), 40) << "the pupil is near black";
  EXPECT_GT(Luma(head.image, pupil), 80) << "the head behind it is not";
  // 50 degrees off the cornea: sclera, bright; 12 degrees: iris, between.
  const Eigen::Vector3d up = (frame.up - frame.up.dot(toward) * toward).normalized();
  auto on_eye = [&](double degrees) {
    const double a = degrees * M_PI / 180.0;
    return PixelOf(camera, centre + radius * (std::cos(a) * toward + std::sin(a) * up));
  };
  const int sclera = Luma(both.image, on_eye(50.0));
  const int iris = Luma(both.image, on_eye(12.0));
  EXPECT_GT(sclera, 150);
  EXPECT_GT(iris, Luma(both.image, pupil) + 20);
  EXPECT_LT(iris, sclera - 60);
  // The iris is not flat: its ring at 12 degrees varies around the pupil.
  int lo = 255, hi = 0;
  const Eigen::Vector3d side = toward.cross(up);
  for (int k = 0; k < 24; ++k) {
    const double phi = 2.0 * M_PI * k / 24.0, a = 12.0 * M_PI / 180.0;
    const Eigen::Vector3d d =
        std::cos(a) * toward + std::sin(a) * (std::cos(phi) * up + std::sin(phi) * side);
    const int l = Luma(both.image, PixelOf(camera, centre + radius * d));
    lo = std::min(lo, l);
    hi = std::max(hi, l);
  }
  EXPECT_GT(hi - lo, 10);

  // With an even supersampling factor the buffers come from a second pass,
  // which must see the part too.
  RenderOptions even = options;
  even.supersample = 2;
  const RenderResult two =
      RenderHead(camera, scene.vertices, faces, scene.appearance, frame, even, 1, {eye});
  EXPECT_GE(two.buffers.FaceAt(pupil.x(), pupil.y()), faces.rows());

  // A part inside the head is hidden by it: nothing changes.
  const RenderPart hidden = MakeSpherePart(centroid, 10.0, toward, frame.up);
  const RenderResult inside =
      RenderHead(camera, scene.vertices, faces, scene.appearance, frame, options, 1, {hidden});
  EXPECT_EQ(inside.image.rgb, head.image.rgb);
  EXPECT_EQ(inside.buffers.depth, head.buffers.depth);
  // An empty part list is the head alone, bit for bit.
  const RenderResult none =
      RenderHead(camera, scene.vertices, faces, scene.appearance, frame, options, 1, {});
  EXPECT_EQ(none.image.rgb, head.image.rgb);
}

}  // namespace
}  // namespace headfit
