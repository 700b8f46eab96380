// Texture layers, the model's texture, and textured rendering.
#include "render/texture.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdlib>
#include <memory>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "render/appearance.h"
#include "render/renderer.h"
#include "render/rig.h"

namespace headfit {
namespace {

// A W x H RGBA texture whose 8x8-texel cells have colour (20 + 30 i,
// 20 + 30 j, 128): i counts cells from the left (u), j from the BOTTOM (v).
constexpr int kCell = 8;
TgaImage CheckerImage(int cells) {
  TgaImage image;
  image.width = image.height = cells * kCell;
  image.channels = 4;
  image.pixels.resize(static_cast<size_t>(image.width) * image.height * 4);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const int i = x / kCell, j = cells - 1 - y / kCell;
      uint8_t* p = &image.pixels[(static_cast<size_t>(y) * image.width + x) * 4];
      p[0] = static_cast<uint8_t>(20 + 30 * i);
      p[1] = static_cast<uint8_t>(20 + 30 * j);
      p[2] = 128;
      p[3] = 255;
    }
  }
  return image;
}

TEST(TextureMapTest, BilinearSamplingWithBottomLeftOrigin) {
  TgaImage image;
  image.width = 2;
  image.height = 2;
  image.channels = 1;
  image.pixels = {0, 255,     // top row
                  255, 188};  // bottom row
  const TextureMap map = TextureMap::FromTga(image);
  // Texel centres: (0.25, 0.25) is the bottom-left texel, (0.25, 0.75) the
  // top-left one.
  EXPECT_NEAR(map.Sample({0.25, 0.75})[0], 0.0, 1e-7);
  EXPECT_NEAR(map.Sample({0.25, 0.25})[0], 1.0, 1e-7);
  // sRGB decoding: code 188 is about 0.5 in linear light.
  EXPECT_NEAR(map.Sample({0.75, 0.25})[1], 0.5029, 1e-3);
  EXPECT_NEAR(map.Sample({0.75, 0.25})[3], 1.0, 1e-7);  // no alpha: opaque
  // Midway between the two left texels: their mean; the centre: all four.
  EXPECT_NEAR(map.Sample({0.25, 0.5})[0], 0.5, 1e-6);
  EXPECT_NEAR(map.Sample({0.5, 0.5})[2], (0.0 + 1.0 + 1.0 + 0.5029) / 4, 1e-3);
  // Beyond the border: clamped to the edge texels, also for wild values.
  EXPECT_NEAR(map.Sample({-3.0, 0.75})[0], 0.0, 1e-7);
  EXPECT_NEAR(map.Sample({0.1, 0.0})[0], 1.0, 1e-7);
  EXPECT_TRUE(map.Sample({1e300, -1e300}).allFinite());
}

TEST(TextureMapTest, AlphaIsKeptLinearAndPremultiplies) {
  TgaImage image;
  image.width = image.height = 1;
  image.channels = 4;
  image.pixels = {255, 0, 128, 51};
  const Eigen::Vector4d t = TextureMap::FromTga(image).Sample({0.5, 0.5});
  // Premultiplied by alpha 0.2.
  EXPECT_NEAR(t[0], 0.2, 1e-6);
  EXPECT_NEAR(t[1], 0.0, 1e-7);
  EXPECT_NEAR(t[2], 0.2 * 0.2158, 1e-3);
  EXPECT_NEAR(t[3], 0.2, 1e-6);
}

TEST(TextureMapTest, FilteringDoesNotBleedTransparentColour) {
  // An opaque red texel beside a transparent green one: halfway between,
  // the colour is half-covered red, with no green in it.
  TgaImage image;
  image.width = 2;
  image.height = 1;
  image.channels = 4;
  image.pixels = {255, 0, 0, 255, 0, 255, 0, 0};
  const Eigen::Vector4d t = TextureMap::FromTga(image).Sample({0.5, 0.5});
  EXPECT_NEAR(t[3], 0.5, 1e-6);
  EXPECT_NEAR(t[0], 0.5, 1e-6);
  EXPECT_NEAR(t[1], 0.0, 1e-7);
}

TEST(SurfaceTextureTest, LoadChecksUvsAndNamesBadFiles) {
  TextureInfo info;
  info.uvs = Eigen::MatrixX2d::Constant(3, 2, 0.5);
  EXPECT_THROW(SurfaceTexture::Load(info, 4), InputError);
  info.uvs(1, 0) = std::nan("");
  EXPECT_THROW(SurfaceTexture::Load(info, 3), InputError);
  info.uvs(1, 0) = 0.5;
  const auto dir = testing::MakeTempDir("surface-texture");
  info.color = dir / "broken.tga";
  WriteFileAtomic(info.color, "not a tga");
  try {
    SurfaceTexture::Load(info, 3);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.tga"), std::string::npos) << e.what();
  }
}

TEST(SurfaceTextureTest, OnlyLadHasATexture) {
  const auto morph = LoadModel(testing::SourceDir() / "sample_data" / "model");
  EXPECT_EQ(morph->Texture(), nullptr);
  EXPECT_FALSE(HeadAppearance(*morph, AppearanceOptions{}).textured());

  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto lad = LoadModel(testing::SharedDataDir() / "lad" / "avatar_lad.xml");
  const TextureInfo* info = lad->Texture();
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->uvs.rows(), lad->NumVertices());
  EXPECT_GE(info->uvs.minCoeff(), 0.0);
  EXPECT_LE(info->uvs.maxCoeff(), 1.0);
  EXPECT_EQ(info->color.filename(), "head_color.tga");
  EXPECT_EQ(info->detail.filename(), "head_skingrain.tga");
  AppearanceOptions options;
  EXPECT_TRUE(HeadAppearance(*lad, options).textured());
  options.texture = "procedural";
  EXPECT_FALSE(HeadAppearance(*lad, options).textured());
  options.texture = "photo";
  EXPECT_THROW(HeadAppearance(*lad, options), InputError);
}

// Lighting that leaves the albedo as it is (pixel = sRGB of the albedo).
RenderOptions FlatLight(int supersample) {
  RenderOptions options;
  options.supersample = supersample;
  options.ambient = 1.0;
  options.key_light = options.fill_light = options.back_light = 0.0;
  return options;
}

TEST(TexturedRenderTest, UvsAreInterpolatedPerspectiveCorrectly) {
  // A rectangle receding from z = 2 (bottom of the image) to z = 8 (top),
  // UVs (0,0) (1,0) (1,1) (0,1) at its corners, with a checker texture.
  // Screen-space (affine) UV interpolation would put much of it in other
  // cells; every pixel must show the cell of the true surface point.
  constexpr int kCells = 8;
  Vertices vertices(4, 3);
  vertices << -1, 1, 2,  //
      1, 1, 2,           //
      1, -1, 8,          //
      -1, -1, 8;
  Faces faces(2, 3);
  faces << 0, 1, 2,  //
      0, 2, 3;
  auto texture = std::make_shared<SurfaceTexture>();
  texture->uvs.resize(4, 2);
  texture->uvs << 0, 0, 1, 0, 1, 1, 0, 1;
  texture->color = TextureMap::FromTga(CheckerImage(kCells));
  const HeadAppearance appearance(vertices, faces, LandmarkMap{}, ModelFrame{}, AppearanceOptions{},
                                  texture);
  ASSERT_TRUE(appearance.textured());
  PinholeCamera camera;
  camera.width = 160;
  camera.height = 120;
  camera.fx = camera.fy = 100.0;
  camera.cx = 79.5;
  camera.cy = 59.5;
  const RenderResult render =
      RenderHead(camera, vertices, faces, appearance, ModelFrame{}, FlatLight(3), 0);

  const Eigen::Vector3d a = vertices.row(0).transpose();
  const Eigen::Vector3d e1 = vertices.row(1).transpose() - a;
  const Eigen::Vector3d e2 = vertices.row(3).transpose() - a;
  const double size = kCells * kCell;
  // Texture coordinate (in texels) of the surface point seen along the ray
  // through image point (px, py): solve a + u e1 + v e2 = t d.
  auto true_uv = [&](double px, double py) {
    const Eigen::Vector3d d((px - camera.cx) / camera.fx, (py - camera.cy) / camera.fy, 1.0);
    Eigen::Matrix3d m;
    m << e1, e2, -d;
    const Eigen::Vector3d s = m.colPivHouseholderQr().solve(-a);
    return Eigen::Vector2d(s[0], s[1]);
  };
  auto cell_of = [&](const Eigen::Vector2d& uv, bool* clear) {
    // Bilinear filtering only mixes cells within half a texel of an edge.
    const Eigen::Vector2d t = uv * size;
    const double fu = std::fmod(t.x(), kCell), fv = std::fmod(t.y(), kCell);
    *clear = uv.minCoeff() > 0.0 && uv.maxCoeff() < 1.0 && fu > 0.6 && fu < kCell - 0.6 &&
             fv > 0.6 && fv < kCell - 0.6;
    return Eigen::Vector2i(static_cast<int>(t.x()) / kCell, static_cast<int>(t.y()) / kCell);
  };
  int checked = 0, affine_would_differ = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      // All nine sub-samples of the pixel must see the same cell.
      bool clear = true;
      const Eigen::Vector2i cell = cell_of(true_uv(x, y), &clear);
      for (int b = -1; b <= 1 && clear; ++b) {
        for (int c = -1; c <= 1 && clear; ++c) {
          bool sub_clear = true;
          if (cell_of(true_uv(x + c / 3.0, y + b / 3.0), &sub_clear) != cell) clear = false;
          clear = clear && sub_clear;
        }
      }
      if (!clear) continue;
      ASSERT_TRUE(render.buffers.Covered(x, y)) << x << "," << y;
      const uint8_t* p = render.image.At(x, y);
      EXPECT_NEAR(p[0], 20 + 30 * cell.x(), 1) << x << "," << y;
      EXPECT_NEAR(p[1], 20 + 30 * cell.y(), 1) << x << "," << y;
      EXPECT_NEAR(p[2], 128, 1) << x << "," << y;
      ++checked;
      // The cell that screen-space interpolation would have given.
      const int f = render.buffers.FaceAt(x, y);
      Eigen::Vector2d q[3];
      for (int k = 0; k < 3; ++k)
        q[k] = camera.ProjectCamera(vertices.row(faces(f, k)).transpose());
      Eigen::Matrix2d m;
      m << q[1] - q[0], q[2] - q[0];
      const Eigen::Vector2d w = m.inverse() * (Eigen::Vector2d(x, y) - q[0]);
      const Eigen::Vector2d affine =
          (1.0 - w[0] - w[1]) * texture->uvs.row(faces(f, 0)).transpose() +
          w[0] * texture->uvs.row(faces(f, 1)).transpose() +
          w[1] * texture->uvs.row(faces(f, 2)).transpose();
      bool unused = false;
      if (cell_of(affine, &unused) != cell) ++affine_would_differ;
    }
  }
  EXPECT_GT(checked, 1500);
  EXPECT_GT(affine_would_differ, 1000);
}

struct LadScene {
  std::unique_ptr<HeadModel> model;
  Vertices vertices;
  PinholeCamera camera;
  explicit LadScene(int width = 240, int height = 180) {
    model = LoadModel(testing::SharedDataDir() / "lad" / "avatar_lad.xml");
    vertices = model->Evaluate(model->NeutralAlpha());
    RigOptions rig;
    rig.width = width;
    rig.height = height;
    rig.views = 3;
    camera = MakeRig(rig, vertices, model->Frame())[1].camera;  // frontal
  }
  RenderResult Render(const HeadAppearance& appearance, int threads) const {
    RenderOptions options;
    options.threads = threads;
    options.noise_sigma = 1.0;
    return RenderHead(camera, vertices, model->GetFaces(), appearance, model->Frame(), options, 1);
  }
};

TEST(TexturedRenderTest, LadTextureChangesTheSkinNotTheGeometry) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const LadScene scene;
  AppearanceOptions options;
  const HeadAppearance textured(*scene.model, options);
  options.texture = "procedural";
  const HeadAppearance procedural(*scene.model, options);
  ASSERT_TRUE(textured.textured());
  const RenderResult a = scene.Render(textured, 2);
  const RenderResult b = scene.Render(procedural, 2);
  EXPECT_EQ(a.buffers.depth, b.buffers.depth);
  EXPECT_EQ(a.buffers.face, b.buffers.face);
  int covered = 0, differing = 0;
  for (int y = 0; y < a.image.height; ++y) {
    for (int x = 0; x < a.image.width; ++x) {
      if (!a.buffers.Covered(x, y)) continue;
      ++covered;
      int diff = 0;
      for (int c = 0; c < 3; ++c) diff += std::abs(a.image.At(x, y)[c] - b.image.At(x, y)[c]);
      if (diff > 6) ++differing;  // beyond the noise
    }
  }
  ASSERT_GT(covered, 5000);
  // The grain darkens the lips, nostrils, lids and ears, and the colour
  // layer paints the mouth cavity.
  EXPECT_GT(differing, covered / 5);
}

TEST(TexturedRenderTest, LadTextureRendersIdenticallyForAnyThreadCount) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const LadScene scene(160, 120);
  const HeadAppearance textured(*scene.model, AppearanceOptions{});
  EXPECT_EQ(scene.Render(textured, 1).image.rgb, scene.Render(textured, 3).image.rgb);
}

TEST(TexturedRenderTest, DetailStrengthScalesTheGrain) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = LoadModel(testing::SharedDataDir() / "lad" / "avatar_lad.xml");
  const HeadAppearance textured(*model, AppearanceOptions{});
  const SurfaceTexture* texture = textured.texture();
  ASSERT_NE(texture, nullptr);
  // The grain's darkest texel where the colour layer is transparent (lip,
  // nostril or ear shading); compare albedos there.
  Eigen::Vector2d darkest(0.5, 0.5);
  double lowest = 2.0;
  for (int y = 0; y < texture->detail.height(); ++y) {
    for (int x = 0; x < texture->detail.width(); ++x) {
      const Eigen::Vector2d uv((x + 0.5) / texture->detail.width(),
                               1.0 - (y + 0.5) / texture->detail.height());
      if (texture->color.Sample(uv)[3] > 0.0) continue;
      const double g = texture->detail.Texel(x, y)[0];
      if (g < lowest) {
        lowest = g;
        darkest = uv;
      }
    }
  }
  ASSERT_LT(lowest, 0.5);
  AppearanceOptions options;
  options.texture_base = "tone";
  options.hair = false;
  const Eigen::Vector3d far_from_features(1e3, 1e3, 1e3);  // no feature there
  std::vector<double> sums;
  for (double strength : {0.0, 1.0, 2.0}) {
    options.texture_detail_strength = strength;
    const HeadAppearance appearance(*model, options);
    sums.push_back(appearance.Albedo(far_from_features, darkest).sum());
  }
  EXPECT_GT(sums[0], sums[1] + 0.1);
  EXPECT_GT(sums[1], sums[2] + 0.05);
  EXPECT_NEAR(sums[1] / sums[0], lowest, 1e-6);
}

}  // namespace
}  // namespace headfit
