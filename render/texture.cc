#include "render/texture.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.h"

namespace headfit {
namespace {

// 8-bit sRGB code -> linear value, computed once.
const std::array<float, 256>& SrgbDecodeTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) {
      const double c = i / 255.0;
      t[i] = static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
    }
    return t;
  }();
  return table;
}

}  // namespace

TextureMap TextureMap::FromTga(const TgaImage& image) {
  const std::array<float, 256>& decode = SrgbDecodeTable();
  TextureMap map;
  map.width_ = image.width;
  map.height_ = image.height;
  map.texels_.resize(static_cast<size_t>(image.width) * image.height * 4);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      float* out = &map.texels_[(static_cast<size_t>(y) * image.width + x) * 4];
      const float alpha = image.channels == 4 ? image.At(x, y, 3) / 255.0f : 1.0f;
      if (image.channels == 1) {
        out[0] = out[1] = out[2] = decode[image.At(x, y, 0)];
      } else {
        // Premultiplied, so that filtering does not bleed the colour of
        // transparent texels (LAD: grey boxes around the lids) into the
        // visible ones.
        for (int c = 0; c < 3; ++c) out[c] = alpha * decode[image.At(x, y, c)];
      }
      out[3] = alpha;
    }
  }
  return map;
}

Eigen::Vector4d TextureMap::Texel(int x, int y) const {
  const float* t = &texels_[(static_cast<size_t>(y) * width_ + x) * 4];
  return {t[0], t[1], t[2], t[3]};
}

Eigen::Vector4d TextureMap::Sample(const Eigen::Vector2d& uv) const {
  // Continuous texel coordinates with texel centres at integers; v grows
  // upwards while rows are stored from the top.
  const double fx = uv.x() * width_ - 0.5;
  const double fy = (1.0 - uv.y()) * height_ - 0.5;
  const double x_floor = std::floor(fx), y_floor = std::floor(fy);
  const double tx = fx - x_floor, ty = fy - y_floor;
  // Clamp in double first: a wild UV must not overflow the int conversion.
  auto clamp_index = [](double i, int size) {
    return static_cast<int>(std::clamp(i, 0.0, static_cast<double>(size - 1)));
  };
  const int x0 = clamp_index(x_floor, width_);
  const int x1 = clamp_index(x_floor + 1.0, width_);
  const int y0 = clamp_index(y_floor, height_);
  const int y1 = clamp_index(y_floor + 1.0, height_);
  const Eigen::Vector4d top = (1.0 - tx) * Texel(x0, y0) + tx * Texel(x1, y0);
  const Eigen::Vector4d bottom = (1.0 - tx) * Texel(x0, y1) + tx * Texel(x1, y1);
  return (1.0 - ty) * top + ty * bottom;
}

SurfaceTexture SurfaceTexture::Load(const TextureInfo& info, int vertex_count) {
  SurfaceTexture texture;
  if (info.uvs.rows() != vertex_count) {
    throw InputError("texture: the model gives " + std::to_string(info.uvs.rows()) + " UVs for " +
                     std::to_string(vertex_count) + " vertices");
  }
  if (!info.uvs.allFinite()) {
    throw InputError("texture: the model's UVs are not all finite");
  }
  texture.uvs = info.uvs;
  if (!info.color.empty()) {
    texture.color = TextureMap::FromTga(ReadTga(info.color));
    texture.description = info.color.filename().string();
  }
  if (!info.detail.empty()) {
    texture.detail = TextureMap::FromTga(ReadTga(info.detail));
    texture.description +=
        (texture.description.empty() ? "" : " + ") + info.detail.filename().string();
  }
  return texture;
}

}  // namespace headfit
