// A deterministic software z-buffer rasteriser.
//
// It only answers "which triangle is nearest at this pixel centre, where on
// it, and how far": per pixel the camera-space depth, the face id and the
// perspective-correct barycentric weights of the ORIGINAL face's vertices.
// Callers interpolate any per-vertex attribute with those weights, so the
// same pass serves shading, visibility queries and overlays.
#ifndef HEADFIT_RENDER_RASTERIZER_H_
#define HEADFIT_RENDER_RASTERIZER_H_

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "core/mesh.h"
#include "render/camera.h"

namespace headfit {

struct RasterOptions {
  // Triangles are clipped against the plane z = near_z (camera units, > 0).
  double near_z = 1e-3;
  // Worker threads; each owns a band of rows, so results never depend on it.
  int threads = 2;
  // Skip triangles seen from their back (a face CCW around its outward
  // normal has a negative signed screen area when y points down).
  bool cull_back_faces = false;

  void Check() const;  // InputError naming "render.*" options
};

struct RasterBuffers {
  int width = 0;
  int height = 0;
  std::vector<float> depth;        // camera z; +infinity where no surface
  std::vector<int> face;           // face index; -1 where no surface
  std::vector<float> barycentric;  // 3 per pixel, weights of face vertices

  static constexpr float kEmptyDepth = std::numeric_limits<float>::infinity();

  size_t Index(int x, int y) const { return static_cast<size_t>(y) * width + x; }
  bool Covered(int x, int y) const { return face[Index(x, y)] >= 0; }
  float DepthAt(int x, int y) const { return depth[Index(x, y)]; }
  int FaceAt(int x, int y) const { return face[Index(x, y)]; }
  Eigen::Vector3d BarycentricAt(int x, int y) const {
    const float* b = &barycentric[Index(x, y) * 3];
    return {b[0], b[1], b[2]};
  }
};

// Rasterises the mesh (world coordinates) into camera.width x camera.height
// pixels, sampling at pixel centres.
RasterBuffers Rasterize(const PinholeCamera& camera, const Vertices& world_vertices,
                        const Faces& faces, const RasterOptions& options);

// Interpolates a per-vertex attribute (#V x C) at a covered pixel.
template <typename Derived>
Eigen::Matrix<double, Derived::ColsAtCompileTime, 1> InterpolateAt(
    const RasterBuffers& buffers, const Faces& faces, const Eigen::MatrixBase<Derived>& attribute,
    int x, int y) {
  const int f = buffers.FaceAt(x, y);
  const Eigen::Vector3d b = buffers.BarycentricAt(x, y);
  return (b[0] * attribute.row(faces(f, 0)) + b[1] * attribute.row(faces(f, 1)) +
          b[2] * attribute.row(faces(f, 2)))
      .transpose()
      .template cast<double>();
}

}  // namespace headfit

#endif  // HEADFIT_RENDER_RASTERIZER_H_
