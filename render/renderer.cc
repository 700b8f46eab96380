#include "render/renderer.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include "core/error.h"
#include "render/noise.h"

namespace headfit {
namespace {

using Eigen::Vector3d;

// Linear [0, 1] -> 8-bit sRGB through a table, so no pow() per pixel.
class SrgbEncoder {
 public:
  static constexpr int kSize = 1 << 14;
  SrgbEncoder() {
    table_.resize(kSize + 1);
    for (int i = 0; i <= kSize; ++i) {
      const double c = static_cast<double>(i) / kSize;
      const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
      table_[i] = static_cast<float>(255.0 * s);
    }
  }
  double Encode(double linear) const {
    const double x = std::clamp(linear, 0.0, 1.0) * kSize;
    const int i = std::min(static_cast<int>(x), kSize - 1);
    const double t = x - i;
    return table_[i] + t * (table_[i + 1] - table_[i]);
  }

 private:
  std::vector<float> table_;
};

const SrgbEncoder& Encoder() {
  static const SrgbEncoder encoder;
  return encoder;
}

// A studio backdrop: a vertical gradient with a soft, very low-frequency
// mottling and vignette; its tint changes per view, so there is nothing on
// it that SIFT could match between views.
Vector3d Backdrop(int x, int y, int width, int height, uint64_t view_seed, const Vector3d& top,
                  const Vector3d& bottom) {
  const double u = (x + 0.5) / width, v = (y + 0.5) / height;
  Vector3d colour = top + v * (bottom - top);
  const double mottle = GradientNoise(u * 1.7, v * 1.7, 0.37, static_cast<uint32_t>(view_seed));
  colour *= 1.0 + 0.10 * mottle;
  const double du = u - 0.5, dv = v - 0.5;
  colour *= 1.0 - 0.35 * (du * du + dv * dv);
  return colour;
}

}  // namespace

void RenderOptions::Check() const {
  if (supersample < 1 || supersample > 8) {
    throw InputError("option 'synth.supersample': must be in [1, 8]");
  }
  if (threads < 1 || threads > 64) throw InputError("option 'synth.threads': must be in [1, 64]");
  if (!(ambient >= 0.0) || !(key_light >= 0.0) || !(fill_light >= 0.0) || !(back_light >= 0.0)) {
    throw InputError("option 'synth.ambient'/'synth.*_light': must be >= 0");
  }
  if (!(noise_sigma >= 0.0 && noise_sigma <= 64.0)) {
    throw InputError("option 'synth.noise': must be in [0, 64]");
  }
}

RenderResult RenderHead(const PinholeCamera& camera, const Vertices& vertices, const Faces& faces,
                        const HeadAppearance& appearance, const ModelFrame& frame,
                        const RenderOptions& options, int view_index,
                        const std::vector<RenderPart>& parts) {
  options.Check();
  const Vertices& base = appearance.base_vertices();
  if (base.rows() != vertices.rows()) {
    throw InputError("render: the base mesh and T(alpha) have different vertex counts");
  }
  // The scene: the head, then each part's faces (ties in the z-buffer keep
  // the earlier face, the head). Without parts it is the head itself.
  const int head_faces = static_cast<int>(faces.rows());
  Vertices scene_vertices_storage;
  Faces scene_faces_storage;
  Vertices part_local;  // local position of each part vertex, in order
  Vertices part_normals;
  std::vector<int> part_face_end;  // scene face id past each part's faces
  if (!parts.empty()) {
    Eigen::Index num_v = vertices.rows(), num_f = faces.rows(), part_v = 0;
    for (const RenderPart& part : parts) {
      if (part.local.rows() != part.vertices.rows()) {
        throw InputError("render: part " + part.name + " has " + std::to_string(part.local.rows()) +
                         " local positions for " + std::to_string(part.vertices.rows()) +
                         " vertices");
      }
      num_v += part.vertices.rows();
      num_f += part.faces.rows();
      part_v += part.vertices.rows();
    }
    scene_vertices_storage.resize(num_v, 3);
    scene_faces_storage.resize(num_f, 3);
    part_local.resize(part_v, 3);
    part_normals.resize(part_v, 3);
    scene_vertices_storage.topRows(vertices.rows()) = vertices;
    scene_faces_storage.topRows(faces.rows()) = faces;
    Eigen::Index v = vertices.rows(), f = faces.rows(), local = 0;
    for (const RenderPart& part : parts) {
      if (part.faces.size() > 0 &&
          (part.faces.minCoeff() < 0 || part.faces.maxCoeff() >= part.vertices.rows())) {
        throw InputError("render: part " + part.name +
                         " has a face with a vertex index out of range");
      }
      scene_vertices_storage.middleRows(v, part.vertices.rows()) = part.vertices;
      scene_faces_storage.middleRows(f, part.faces.rows()) =
          part.faces.array() + static_cast<int>(v);
      part_local.middleRows(local, part.vertices.rows()) = part.local;
      part_normals.middleRows(local, part.vertices.rows()) =
          VertexNormals(part.vertices, part.faces);
      v += part.vertices.rows();
      f += part.faces.rows();
      local += part.vertices.rows();
      part_face_end.push_back(static_cast<int>(f));
    }
  }
  const Vertices& scene_vertices = parts.empty() ? vertices : scene_vertices_storage;
  const Faces& scene_faces = parts.empty() ? faces : scene_faces_storage;
  const int head_vertices = static_cast<int>(vertices.rows());

  const int s = options.supersample;
  const PinholeCamera fine_camera = camera.Supersampled(s);
  RasterOptions raster;
  raster.threads = options.threads;
  // Near plane at 1% of the distance to the mesh centroid keeps clipping
  // away from the head yet avoids a degenerate projection.
  const Vector3d centroid = vertices.colwise().mean().transpose();
  raster.near_z = std::max(1e-9, 0.01 * camera.ToCamera(centroid).z());
  const RasterBuffers fine = Rasterize(fine_camera, scene_vertices, scene_faces, raster);
  const Vertices normals = VertexNormals(vertices, faces);

  const Vector3d up = frame.up.normalized();
  const Vector3d forward = (frame.forward - frame.forward.dot(up) * up).normalized();
  const Vector3d left = up.cross(forward);
  const Vector3d key = (0.45 * left + 0.55 * up + 0.75 * forward).normalized();
  const Vector3d fill = (-0.7 * left + 0.05 * up + 0.6 * forward).normalized();
  const Vector3d rim = (0.2 * left + 0.4 * up - 0.9 * forward).normalized();
  const Vector3d eye = camera.Center();

  const uint64_t view_seed = HashCombine(options.seed, static_cast<uint64_t>(view_index));
  Random tint(view_seed);
  const Vector3d top =
      Vector3d(0.30, 0.34, 0.40) +
      Vector3d(tint.Uniform(-0.06, 0.06), tint.Uniform(-0.06, 0.06), tint.Uniform(-0.06, 0.06));
  const Vector3d bottom = 0.45 * top + Vector3d(0.03, 0.03, 0.03);

  RenderResult result;
  result.image = Image(camera.width, camera.height);
  std::vector<float> linear(static_cast<size_t>(camera.width) * camera.height * 3, 0.0f);
  const double inv_samples = 1.0 / (s * s);
  const SurfaceTexture* texture = appearance.texture();

  // A per-vertex attribute at barycentric weights w of a face's corners.
  auto Blend = [](const auto& rows, int i0, int i1, int i2, const Eigen::Vector3d& w) {
    return Vector3d(w[0] * rows.row(i0).transpose() + w[1] * rows.row(i1).transpose() +
                    w[2] * rows.row(i2).transpose());
  };
  // Lambert + ambient for an interpolated normal at world_p. Two-sided: a
  // surface seen from behind (inside of the neck opening) is lit as if
  // facing the camera.
  auto Light = [&](Vector3d n, const Vector3d& world_p) {
    const double length = n.norm();
    n = length > 0.0 ? Vector3d(n / length) : Vector3d((eye - world_p).normalized());
    if (n.dot(eye - world_p) < 0.0) n = -n;
    return options.ambient + options.key_light * std::max(0.0, n.dot(key)) +
           options.fill_light * std::max(0.0, n.dot(fill)) +
           options.back_light * std::max(0.0, n.dot(rim));
  };
  // One sample on a render part: its albedo at the interpolated local
  // position, lit like the skin.
  auto ShadePart = [&](int f, const Eigen::Vector3d& w) -> Vector3d {
    size_t part = 0;
    while (static_cast<int>(part) + 1 < static_cast<int>(part_face_end.size()) &&
           f >= part_face_end[part])
      ++part;
    const int i0 = scene_faces(f, 0), i1 = scene_faces(f, 1), i2 = scene_faces(f, 2);
    const int j0 = i0 - head_vertices, j1 = i1 - head_vertices, j2 = i2 - head_vertices;
    const Vector3d world_p = Blend(scene_vertices, i0, i1, i2, w);
    const Vector3d local_p = Blend(part_local, j0, j1, j2, w);
    const double light = Light(Blend(part_normals, j0, j1, j2, w), world_p);
    return light * appearance.PartAlbedo(parts[part].kind, local_p);
  };

  auto shade_rows = [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        Vector3d sum = Vector3d::Zero();
        int empty = 0;
        for (int b = 0; b < s; ++b) {
          for (int a = 0; a < s; ++a) {
            const int fx = s * x + a, fy = s * y + b;
            const int f = fine.FaceAt(fx, fy);
            if (f < 0) {
              ++empty;
              continue;
            }
            const Eigen::Vector3d w = fine.BarycentricAt(fx, fy);
            if (f >= head_faces) {
              sum += ShadePart(f, w);
              continue;
            }
            const int i0 = faces(f, 0), i1 = faces(f, 1), i2 = faces(f, 2);
            const Vector3d base_p = Blend(base, i0, i1, i2, w);
            const Vector3d world_p = Blend(vertices, i0, i1, i2, w);
            const double light = Light(Blend(normals, i0, i1, i2, w), world_p);
            if (texture != nullptr) {
              // Perspective-correct like every attribute: the weights are.
              const Eigen::Vector2d uv = w[0] * texture->uvs.row(i0).transpose() +
                                         w[1] * texture->uvs.row(i1).transpose() +
                                         w[2] * texture->uvs.row(i2).transpose();
              sum += light * appearance.Albedo(base_p, uv);
            } else {
              sum += light * appearance.Albedo(base_p);
            }
          }
        }
        if (empty > 0) {
          sum += empty * Backdrop(x, y, camera.width, camera.height, view_seed, top, bottom);
        }
        float* out = &linear[(static_cast<size_t>(y) * camera.width + x) * 3];
        for (int c = 0; c < 3; ++c) out[c] = static_cast<float>(sum[c] * inv_samples);
      }
    }
  };
  const int threads = std::min(options.threads, std::max(1, camera.height));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) {
    pool.emplace_back(shade_rows, camera.height * t / threads, camera.height * (t + 1) / threads);
  }
  shade_rows(0, camera.height / threads);
  for (auto& thread : pool) thread.join();

  // Encode and add noise sequentially: one generator, one order.
  Random noise(HashCombine(view_seed, 0x6e6f697365ULL));
  const SrgbEncoder& encoder = Encoder();
  for (size_t i = 0; i < linear.size(); ++i) {
    double value = encoder.Encode(linear[i]);
    if (options.noise_sigma > 0.0) value += options.noise_sigma * noise.Gaussian();
    result.image.rgb[i] = static_cast<uint8_t>(std::clamp(std::floor(value + 0.5), 0.0, 255.0));
  }

  // Full-resolution buffers: the centre sample of each pixel when the
  // supersampling factor is odd, else a separate pass at pixel centres.
  if (s % 2 == 1) {
    RasterBuffers& out = result.buffers;
    out.width = camera.width;
    out.height = camera.height;
    const size_t pixels = static_cast<size_t>(camera.width) * camera.height;
    out.depth.resize(pixels);
    out.face.resize(pixels);
    out.barycentric.resize(pixels * 3);
    const int c = s / 2;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const size_t from = fine.Index(s * x + c, s * y + c), to = out.Index(x, y);
        out.depth[to] = fine.depth[from];
        out.face[to] = fine.face[from];
        for (int k = 0; k < 3; ++k) out.barycentric[to * 3 + k] = fine.barycentric[from * 3 + k];
      }
    }
  } else {
    result.buffers = Rasterize(camera, scene_vertices, scene_faces, raster);
  }
  result.head_face_count = head_faces;
  return result;
}

}  // namespace headfit
