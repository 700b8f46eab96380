// Image textures mapped through per-vertex UVs: a bilinear sampler over a
// TGA layer, and a model's texture (TextureInfo) loaded for the renderer.
#ifndef HEADFIT_RENDER_TEXTURE_H_
#define HEADFIT_RENDER_TEXTURE_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "models/model.h"
#include "render/tga.h"

namespace headfit {

// One texture layer as linear values, sampled bilinearly with UV (0, 0) at
// the bottom-left of the image and (1, 1) at the top-right; texel centres
// sit at ((i + 0.5) / width, (j + 0.5) / height) and lookups beyond the
// border clamp to the edge texels. The renderer's supersampling provides
// the anti-aliasing (LAD's 512^2 layers are magnified in 1024x768 photos, so
// no mip-mapping is needed).
class TextureMap {
 public:
  TextureMap() = default;
  // Colour and grey values are decoded from sRGB to linear (8-bit files
  // store display values); alpha stays as is. Grey images fill R, G and B;
  // images without alpha get alpha 1.
  static TextureMap FromTga(const TgaImage& image);

  bool empty() const { return width_ == 0; }
  int width() const { return width_; }
  int height() const { return height_; }
  // Linear (R, G, B, A), each in [0, 1], with R, G, B premultiplied by A
  // (filtering premultiplied values keeps transparent texels' colour out):
  // composite as under * (1 - A) + RGB.
  Eigen::Vector4d Sample(const Eigen::Vector2d& uv) const;
  // The texel in column x, row y counted from the top (no filtering).
  Eigen::Vector4d Texel(int x, int y) const;

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<float> texels_;  // RGBA, rows from the top
};

// A model's texture, loaded: the UVs and the colour and detail layers.
struct SurfaceTexture {
  Eigen::Matrix<double, Eigen::Dynamic, 2> uvs;  // per vertex
  TextureMap color;         // composited over the skin by its alpha; may be empty
  TextureMap detail;        // multiplies the skin per channel; may be empty
  std::string description;  // file names, for logs

  // Reads the TGA files of `info` (InputError naming a bad file).
  // `vertex_count` must match the UV rows (InputError otherwise).
  static SurfaceTexture Load(const TextureInfo& info, int vertex_count);
};

}  // namespace headfit

#endif  // HEADFIT_RENDER_TEXTURE_H_
