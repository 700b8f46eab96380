#include "render/overlay.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace headfit {

void DrawPoint(Image& image, const Eigen::Vector2d& centre, double radius, const Rgb& colour) {
  const int x0 = static_cast<int>(std::floor(centre.x() - radius));
  const int x1 = static_cast<int>(std::ceil(centre.x() + radius));
  const int y0 = static_cast<int>(std::floor(centre.y() - radius));
  const int y1 = static_cast<int>(std::ceil(centre.y() + radius));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (!image.Contains(x, y)) continue;
      if ((Eigen::Vector2d(x, y) - centre).norm() > radius) continue;
      std::copy(colour.begin(), colour.end(), image.At(x, y));
    }
  }
}

namespace {

// Steps along a segment at sub-pixel spacing; `keep` decides per point.
template <typename Keep>
void Walk(Image& image, const Eigen::Vector2d& from, const Eigen::Vector2d& to, double thickness,
          const Rgb& colour, Keep keep) {
  const double length = (to - from).norm();
  if (!std::isfinite(length)) return;
  const int steps = std::max(1, static_cast<int>(std::ceil(length * 2.0)));
  const double radius = std::max(0.5, 0.5 * thickness);
  for (int i = 0; i <= steps; ++i) {
    const double t = static_cast<double>(i) / steps;
    const Eigen::Vector2d p = from + t * (to - from);
    if (!keep(t, p)) continue;
    DrawPoint(image, p, radius, colour);
  }
}

}  // namespace

void DrawLine(Image& image, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
              double thickness, const Rgb& colour) {
  Walk(image, from, to, thickness, colour, [](double, const Eigen::Vector2d&) { return true; });
}

void DrawWireframe(Image& image, const PinholeCamera& camera, const Vertices& vertices,
                   const Faces& faces, const Rgb& colour, const RasterBuffers* visibility) {
  std::vector<char> visible_face(static_cast<size_t>(faces.rows()), visibility ? 0 : 1);
  if (visibility != nullptr) {
    for (int f : visibility->face) {
      if (f >= 0 && f < faces.rows()) visible_face[f] = 1;
    }
  }
  for (int f = 0; f < faces.rows(); ++f) {
    if (!visible_face[f]) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = camera.ToCamera(vertices.row(faces(f, k)).transpose());
      const Eigen::Vector3d b = camera.ToCamera(vertices.row(faces(f, (k + 1) % 3)).transpose());
      if (a.z() <= 0.0 || b.z() <= 0.0) continue;
      const Eigen::Vector2d pa = camera.ProjectCamera(a), pb = camera.ProjectCamera(b);
      Walk(image, pa, pb, 1.0, colour, [&](double t, const Eigen::Vector2d& p) {
        if (visibility == nullptr) return true;
        const int x = static_cast<int>(std::lround(p.x()));
        const int y = static_cast<int>(std::lround(p.y()));
        if (x < 0 || y < 0 || x >= visibility->width || y >= visibility->height) return false;
        // Depth along the edge (1/z is linear in screen space).
        const double z = 1.0 / ((1.0 - t) / a.z() + t / b.z());
        return z <= visibility->DepthAt(x, y) * (1.0 + 1e-3) + 1e-9;
      });
    }
  }
}

}  // namespace headfit
