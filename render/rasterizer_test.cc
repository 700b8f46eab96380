#include "render/rasterizer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "render/camera.h"
#include "render/test_head_model.h"

namespace headfit {
namespace {

PinholeCamera TestCamera(int width = 160, int height = 120) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = 150.0;
  camera.cx = 0.5 * (width - 1);
  camera.cy = 0.5 * (height - 1);
  return camera;  // identity pose: world = camera frame
}

// A quad strongly tilted in depth (z from 2 to 8), split in two triangles.
Mesh TiltedQuad() {
  Mesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << -3, -2, 2, 3, -2, 2, 3, 2, 8, -3, 2, 8;
  mesh.faces.resize(2, 3);
  mesh.faces << 0, 2, 1, 0, 3, 2;
  return mesh;
}

TEST(RasterizerTest, PerspectiveCorrectInterpolationReprojectsToPixelCentre) {
  const PinholeCamera camera = TestCamera();
  const Mesh quad = TiltedQuad();
  const RasterBuffers buffers = Rasterize(camera, quad.vertices, quad.faces, {});
  // Interpolating world positions with the returned weights must give the
  // surface point seen through the pixel centre; screen-linear weights would
  // miss it by many pixels on this tilted quad.
  constexpr double kPixelTolerance = 1e-3;
  constexpr double kDepthRelTolerance = 1e-5;
  int covered = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      if (!buffers.Covered(x, y)) continue;
      ++covered;
      const Eigen::Vector3d p = InterpolateAt(buffers, quad.faces, quad.vertices, x, y);
      const Eigen::Vector2d pixel = camera.ProjectCamera(camera.ToCamera(p));
      EXPECT_NEAR(pixel.x(), x, kPixelTolerance);
      EXPECT_NEAR(pixel.y(), y, kPixelTolerance);
      EXPECT_NEAR(p.z(), buffers.DepthAt(x, y), kDepthRelTolerance * p.z());
      const Eigen::Vector3d w = buffers.BarycentricAt(x, y);
      EXPECT_NEAR(w.sum(), 1.0, 1e-5);
      EXPECT_GE(w.minCoeff(), -1e-5);
    }
  }
  EXPECT_GT(covered, camera.width * camera.height / 4);
}

TEST(RasterizerTest, NearerTriangleWinsInEitherOrder) {
  const PinholeCamera camera = TestCamera();
  Mesh mesh;
  mesh.vertices.resize(6, 3);
  mesh.vertices << -1, -1, 5, 1, -1, 5, 0, 1, 5, -1, -1, 3, 1, -1, 3, 0, 1, 3;
  for (int order = 0; order < 2; ++order) {
    mesh.faces.resize(2, 3);
    if (order == 0) {
      mesh.faces << 0, 1, 2, 3, 4, 5;
    } else {
      mesh.faces << 3, 4, 5, 0, 1, 2;
    }
    const RasterBuffers buffers = Rasterize(camera, mesh.vertices, mesh.faces, {});
    const int cx = camera.width / 2, cy = camera.height / 2;
    EXPECT_NEAR(buffers.DepthAt(cx, cy), 3.0, 1e-5);
    EXPECT_EQ(buffers.FaceAt(cx, cy), order == 0 ? 1 : 0);
  }
}

TEST(RasterizerTest, ClipsTrianglesCrossingTheNearPlane) {
  const PinholeCamera camera = TestCamera();
  Mesh mesh;
  mesh.vertices.resize(3, 3);
  // One vertex behind the camera: only the part with z >= near is drawn,
  // and every drawn depth respects the near plane.
  mesh.vertices << -1, 0.5, 4, 1, 0.5, 4, 0, 0.5, -2;
  mesh.faces.resize(1, 3);
  mesh.faces << 0, 1, 2;
  RasterOptions options;
  options.near_z = 0.5;
  const RasterBuffers buffers = Rasterize(camera, mesh.vertices, mesh.faces, options);
  int covered = 0;
  for (int i = 0; i < camera.width * camera.height; ++i) {
    if (buffers.face[i] < 0) continue;
    ++covered;
    EXPECT_GE(buffers.depth[i], 0.5f - 1e-5f);
  }
  EXPECT_GT(covered, 100);
}

TEST(RasterizerTest, ThreadCountDoesNotChangeTheResult) {
  const auto model = MakeTestHeadModel(24);
  const Vertices v = model->Evaluate(model->NeutralAlpha());
  PinholeCamera camera = TestCamera(97, 61);
  camera.camera_from_world = LookAt({40, 30, 400}, {0, 0, 0}, {0, 1, 0});
  RasterOptions one, three;
  one.threads = 1;
  three.threads = 3;
  const RasterBuffers a = Rasterize(camera, v, model->GetFaces(), one);
  const RasterBuffers b = Rasterize(camera, v, model->GetFaces(), three);
  EXPECT_EQ(a.face, b.face);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.barycentric, b.barycentric);
}

TEST(RasterizerTest, BackFaceCullingKeepsTheVisibleSurfaceOfAClosedMesh) {
  const auto model = MakeTestHeadModel(24);
  const Vertices v = model->Evaluate(model->NeutralAlpha());
  PinholeCamera camera = TestCamera();
  camera.camera_from_world = LookAt({0, 0, 500}, {0, 0, 0}, {0, 1, 0});
  RasterOptions cull;
  cull.cull_back_faces = true;
  const RasterBuffers all = Rasterize(camera, v, model->GetFaces(), {});
  const RasterBuffers front = Rasterize(camera, v, model->GetFaces(), cull);
  int covered = 0;
  for (size_t i = 0; i < all.face.size(); ++i) {
    covered += all.face[i] >= 0;
    EXPECT_EQ(all.face[i], front.face[i]);
  }
  EXPECT_GT(covered, 1000);
}

TEST(CameraTest, LookAtFollowsOpenCvAxes) {
  const Eigen::Matrix4d m = LookAt({0, 0, 10}, {0, 0, 0}, {0, 1, 0});
  PinholeCamera camera = TestCamera();
  camera.camera_from_world = m;
  EXPECT_NEAR(camera.ToCamera({0, 0, 0}).z(), 10.0, 1e-12);
  // World up appears towards smaller image y.
  EXPECT_LT(camera.ToCamera({0, 1, 0}).y(), 0.0);
  EXPECT_NEAR((camera.Center() - Eigen::Vector3d(0, 0, 10)).norm(), 0.0, 1e-12);
  const PinholeCamera fine = camera.Supersampled(3);
  // The centre sub-pixel (1, 1) of pixel (0, 0) sees pixel centre (0, 0).
  const Eigen::Vector3d p(0.1, -0.2, 5.0);
  const Eigen::Vector2d coarse = camera.ProjectCamera(p), dense = fine.ProjectCamera(p);
  EXPECT_NEAR(dense.x(), 3 * coarse.x() + 1, 1e-9);
  EXPECT_NEAR(dense.y(), 3 * coarse.y() + 1, 1e-9);
}

}  // namespace
}  // namespace headfit
