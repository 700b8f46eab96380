// Drawing over images: points, lines and mesh wireframes (for landmark
// checks, reports and debugging). Pixel coordinates as in camera.h.
#ifndef HEADFIT_RENDER_OVERLAY_H_
#define HEADFIT_RENDER_OVERLAY_H_

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "core/mesh.h"
#include "render/camera.h"
#include "render/image.h"
#include "render/rasterizer.h"

namespace headfit {

using Rgb = std::array<uint8_t, 3>;

// A filled disc of `radius` pixels centred at `centre`.
void DrawPoint(Image& image, const Eigen::Vector2d& centre, double radius, const Rgb& colour);
// A straight segment, `thickness` pixels wide.
void DrawLine(Image& image, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
              double thickness, const Rgb& colour);
// The mesh's edges as seen by `camera`. With `visibility` (buffers from the
// same camera and mesh), only edges of faces that own a visible pixel, and
// only their unoccluded parts, are drawn.
void DrawWireframe(Image& image, const PinholeCamera& camera, const Vertices& vertices,
                   const Faces& faces, const Rgb& colour,
                   const RasterBuffers* visibility = nullptr);

}  // namespace headfit

#endif  // HEADFIT_RENDER_OVERLAY_H_
