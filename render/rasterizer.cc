#include "render/rasterizer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <thread>

#include "core/error.h"

namespace headfit {
namespace {

// A vertex of a (possibly clipped) triangle: camera-space position and its
// weights with respect to the original face's three vertices.
struct ClipVertex {
  Eigen::Vector3d camera;
  Eigen::Vector3d weights;
};

// A screen-space triangle ready for scan conversion.
struct ScreenTriangle {
  int face = 0;
  double x[3], y[3];  // pixel coordinates
  double inv_z[3];    // 1 / camera z
  Eigen::Vector3d weights[3];
  int min_x, max_x, min_y, max_y;  // inclusive pixel bounds (clamped)
};

double Edge(double ax, double ay, double bx, double by, double px, double py) {
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

// Sutherland-Hodgman against z >= near: a triangle becomes 0, 3 or 4 vertices.
int ClipNear(const std::array<ClipVertex, 3>& in, double near_z, std::array<ClipVertex, 4>& out) {
  int count = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % 3];
    const bool a_in = a.camera.z() >= near_z;
    const bool b_in = b.camera.z() >= near_z;
    if (a_in) out[count++] = a;
    if (a_in != b_in) {
      const double t = (near_z - a.camera.z()) / (b.camera.z() - a.camera.z());
      out[count++] = {a.camera + t * (b.camera - a.camera),
                      a.weights + t * (b.weights - a.weights)};
    }
  }
  return count;
}

void ScanConvert(const ScreenTriangle& tri, int row_begin, int row_end, RasterBuffers& buffers) {
  const double area = Edge(tri.x[0], tri.y[0], tri.x[1], tri.y[1], tri.x[2], tri.y[2]);
  if (area == 0.0 || !std::isfinite(area)) return;
  const double inv_area = 1.0 / area;
  const int y0 = std::max(tri.min_y, row_begin);
  const int y1 = std::min(tri.max_y, row_end - 1);
  for (int py = y0; py <= y1; ++py) {
    for (int px = tri.min_x; px <= tri.max_x; ++px) {
      // Screen-space barycentrics; inclusive on every edge so that shared
      // edges never leave holes (the depth test resolves double hits).
      const double l0 = Edge(tri.x[1], tri.y[1], tri.x[2], tri.y[2], px, py) * inv_area;
      const double l1 = Edge(tri.x[2], tri.y[2], tri.x[0], tri.y[0], px, py) * inv_area;
      const double l2 = 1.0 - l0 - l1;
      if (l0 < 0.0 || l1 < 0.0 || l2 < 0.0) continue;
      // 1/z is affine in screen space; dividing by it makes the attribute
      // weights perspective-correct.
      const double inv_z = l0 * tri.inv_z[0] + l1 * tri.inv_z[1] + l2 * tri.inv_z[2];
      if (!(inv_z > 0.0)) continue;
      const double z = 1.0 / inv_z;
      const size_t index = buffers.Index(px, py);
      if (!(static_cast<float>(z) < buffers.depth[index])) continue;
      const double w0 = l0 * tri.inv_z[0] * z;
      const double w1 = l1 * tri.inv_z[1] * z;
      const double w2 = l2 * tri.inv_z[2] * z;
      const Eigen::Vector3d weights =
          w0 * tri.weights[0] + w1 * tri.weights[1] + w2 * tri.weights[2];
      buffers.depth[index] = static_cast<float>(z);
      buffers.face[index] = tri.face;
      float* b = &buffers.barycentric[index * 3];
      b[0] = static_cast<float>(weights[0]);
      b[1] = static_cast<float>(weights[1]);
      b[2] = static_cast<float>(weights[2]);
    }
  }
}

}  // namespace

void RasterOptions::Check() const {
  if (!(near_z > 0.0)) throw InputError("option 'render.near_z': must be > 0");
  if (threads < 1 || threads > 64) {
    throw InputError("option 'render.threads': must be in [1, 64]");
  }
}

RasterBuffers Rasterize(const PinholeCamera& camera, const Vertices& world_vertices,
                        const Faces& faces, const RasterOptions& options) {
  options.Check();
  RasterBuffers buffers;
  buffers.width = camera.width;
  buffers.height = camera.height;
  const size_t pixels = static_cast<size_t>(camera.width) * camera.height;
  buffers.depth.assign(pixels, RasterBuffers::kEmptyDepth);
  buffers.face.assign(pixels, -1);
  buffers.barycentric.assign(pixels * 3, 0.0f);
  if (pixels == 0) return buffers;

  // Transform once.
  const Eigen::Matrix3d rotation = camera.camera_from_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d translation = camera.camera_from_world.topRightCorner<3, 1>();
  Vertices camera_vertices =
      (world_vertices * rotation.transpose()).rowwise() + translation.transpose();

  std::vector<ScreenTriangle> triangles;
  triangles.reserve(static_cast<size_t>(faces.rows()));
  const std::array<Eigen::Vector3d, 3> unit = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                               Eigen::Vector3d::UnitZ()};
  for (int f = 0; f < faces.rows(); ++f) {
    std::array<ClipVertex, 3> in;
    for (int k = 0; k < 3; ++k) {
      in[k] = {camera_vertices.row(faces(f, k)).transpose(), unit[k]};
    }
    std::array<ClipVertex, 4> clipped;
    const int count = ClipNear(in, options.near_z, clipped);
    // Fan-triangulate the clipped polygon (1 or 2 triangles).
    for (int t = 1; t + 1 < count; ++t) {
      ScreenTriangle tri;
      tri.face = f;
      const int ids[3] = {0, t, t + 1};
      double min_x = 1e300, max_x = -1e300, min_y = 1e300, max_y = -1e300;
      for (int k = 0; k < 3; ++k) {
        const ClipVertex& v = clipped[ids[k]];
        const Eigen::Vector2d p = camera.ProjectCamera(v.camera);
        tri.x[k] = p.x();
        tri.y[k] = p.y();
        tri.inv_z[k] = 1.0 / v.camera.z();
        tri.weights[k] = v.weights;
        min_x = std::min(min_x, p.x());
        max_x = std::max(max_x, p.x());
        min_y = std::min(min_y, p.y());
        max_y = std::max(max_y, p.y());
      }
      if (options.cull_back_faces &&
          Edge(tri.x[0], tri.y[0], tri.x[1], tri.y[1], tri.x[2], tri.y[2]) >= 0.0) {
        continue;
      }
      if (max_x < 0.0 || max_y < 0.0 || min_x > camera.width - 1 || min_y > camera.height - 1) {
        continue;
      }
      tri.min_x = std::max(0, static_cast<int>(std::ceil(min_x)));
      tri.max_x = std::min(camera.width - 1, static_cast<int>(std::floor(max_x)));
      tri.min_y = std::max(0, static_cast<int>(std::ceil(min_y)));
      tri.max_y = std::min(camera.height - 1, static_cast<int>(std::floor(max_y)));
      if (tri.min_x > tri.max_x || tri.min_y > tri.max_y) continue;
      triangles.push_back(tri);
    }
  }

  // Each thread owns a contiguous band of rows and visits the triangles in
  // face order, so the result is the same for any thread count.
  const int threads = std::min(options.threads, camera.height);
  auto work = [&](int band) {
    const int row_begin = camera.height * band / threads;
    const int row_end = camera.height * (band + 1) / threads;
    for (const ScreenTriangle& tri : triangles) {
      if (tri.max_y < row_begin || tri.min_y >= row_end) continue;
      ScanConvert(tri, row_begin, row_end, buffers);
    }
  };
  std::vector<std::thread> pool;
  for (int band = 1; band < threads; ++band) pool.emplace_back(work, band);
  work(0);
  for (auto& thread : pool) thread.join();
  return buffers;
}

}  // namespace headfit
