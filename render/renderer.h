// Photographs of a head: rasterise with supersampling, shade each sample
// (Lambert + ambient, lights fixed in the model frame, albedo from
// HeadAppearance at the interpolated base position), average, add sensor
// noise, and composite over a smooth backdrop that changes per view. A
// textured appearance also gets the perspective-correct UV of each sample.
#ifndef HEADFIT_RENDER_RENDERER_H_
#define HEADFIT_RENDER_RENDERER_H_

#include <cstdint>
#include <vector>

#include "core/config.h"
#include "core/mesh.h"
#include "models/model.h"
#include "render/appearance.h"
#include "render/camera.h"
#include "render/image.h"
#include "render/rasterizer.h"

namespace headfit {

struct RenderOptions {
  // Samples per pixel along each axis (odd values put one sample exactly at
  // the pixel centre, which then also gives the returned buffers).
  int supersample = 3;
  // Rasteriser / shading threads; the output does not depend on it.
  int threads = 2;
  // Ambient light (fraction of albedo).
  double ambient = 0.30;
  // Key, fill and back light intensities; the lights are fixed in the model
  // frame, so a surface point looks the same from every camera (Lambert).
  double key_light = 0.80;
  double fill_light = 0.30;
  double back_light = 0.25;
  // Standard deviation of Gaussian pixel noise in 8-bit units (0 = none).
  double noise_sigma = 0.0;
  // Seed for the backdrop and noise (mixed with the view index).
  uint64_t seed = 0;

  void Check() const;  // InputError naming "synth.*" options
};

struct RenderResult {
  Image image;
  // Depth / face id / barycentrics at the pixel centres of `image`, of the
  // head and the render parts together: ids below head_face_count are head
  // faces, the parts' faces follow in order (see RenderHead).
  RasterBuffers buffers;
  int head_face_count = 0;
};

// Renders `vertices` (T(alpha), world = model frame) seen by `camera`.
// `view_index` varies the backdrop and the noise between views.
// `parts` (HeadModel::RenderParts, e.g. LAD's eyeballs; same frame) are
// drawn into the same z-buffer after the head, so they hide and are hidden
// by it, shaded with HeadAppearance::PartAlbedo at their local positions
// and the same lights. Without parts the result is exactly the head alone.
RenderResult RenderHead(const PinholeCamera& camera, const Vertices& vertices, const Faces& faces,
                        const HeadAppearance& appearance, const ModelFrame& frame,
                        const RenderOptions& options, int view_index,
                        const std::vector<RenderPart>& parts = {});

}  // namespace headfit

#endif  // HEADFIT_RENDER_RENDERER_H_
