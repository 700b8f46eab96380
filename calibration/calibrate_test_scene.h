// Test-only: a synthetic head scene (base mesh O, a known smooth deformation
// and similarity, cameras, noisy points with outliers, noisy landmarks) for
// the calibrate tests. Included by calibrate_test.cc and
// calibrate_slow_test.cc only.
#ifndef HEADFIT_CALIBRATION_CALIBRATE_TEST_SCENE_H_
#define HEADFIT_CALIBRATION_CALIBRATE_TEST_SCENE_H_

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include "calibration/calibrate.h"

namespace headfit {
namespace test_scene {

// ---- a synthetic head: an icosphere ellipsoid with a nose ----------------

inline Mesh Icosphere(int subdivisions) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                c = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    f = next;
  }
  Mesh mesh;
  mesh.vertices.resize(v.size(), 3);
  for (size_t i = 0; i < v.size(); ++i) mesh.vertices.row(i) = v[i];
  mesh.faces.resize(f.size(), 3);
  for (size_t i = 0; i < f.size(); ++i) mesh.faces.row(i) = f[i];
  return mesh;
}

// Base model O: a head-sized ellipsoid (mm) looking along +z with a nose.
inline Mesh BaseHead() {
  Mesh mesh = Icosphere(4);
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::Vector3d d = mesh.vertices.row(i);
    Eigen::Vector3d p(75 * d.x(), 105 * d.y(), 90 * d.z());
    const double nose = std::exp(-(d.x() * d.x() + d.y() * d.y()) / 0.02);
    if (d.z() > 0) p.z() += 20 * nose;
    mesh.vertices.row(i) = p;
  }
  return mesh;
}

// The truth's smooth deformation: a few percent of the head height.
inline Eigen::Vector3d Deform(const Eigen::Vector3d& p) {
  const double h = 210.0;
  const Eigen::Vector3d u = p / h;
  return p + h * Eigen::Vector3d(0.012 * std::sin(4 * u.y()) + 0.01 * u.x(),
                                 0.01 * std::cos(3 * u.x()) - 0.008 * u.z(),
                                 0.015 * std::sin(5 * u.x() + 1) * std::cos(4 * u.y()));
}

struct Scene {
  Mesh base;
  Mesh truth_model;  // deformed O in the model frame
  Similarity world_from_model;
  CalibrationInput input;
  std::vector<bool> front;  // vertices in the data-covered region
};

// Views on an arc in front of the head, points sampled on the front of the
// truth (noise + outliers + a background wall), landmarks with noise.
inline Scene MakeScene(bool deform, int num_points, unsigned seed) {
  Scene s;
  s.base = BaseHead();
  s.truth_model = s.base;
  if (deform) {
    for (int i = 0; i < s.base.num_vertices(); ++i) {
      s.truth_model.vertices.row(i) = Deform(s.base.vertices.row(i).transpose());
    }
  }
  s.world_from_model.scale = 0.0137;  // SfM units are arbitrary
  s.world_from_model.rotation =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  s.world_from_model.translation = Eigen::Vector3d(0.5, -1.0, 4.0);
  const Similarity& w = s.world_from_model;
  const Vertices truth_world = w.Apply(s.truth_model.vertices);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uniform(0, 1);
  const double h = 210.0 * w.scale;

  // Landmarks: 68 vertices spread over the face, on the front.
  LandmarkMap map;
  for (int i = 0; i < kNumIbugLandmarks; ++i) {
    const double ax = -0.9 + 1.8 * (i % 9) / 8.0, ay = -0.8 + 1.4 * (i / 9) / 7.0;
    const Eigen::Vector3d dir =
        Eigen::Vector3d(std::sin(ax) * 0.8, std::sin(ay) * 0.8, 1).normalized();
    int best = 0;
    double best_dot = -2;
    for (int v = 0; v < s.base.num_vertices(); ++v) {
      const Eigen::Vector3d n = s.base.vertices.row(v).normalized();
      if (n.dot(dir) > best_dot) {
        best_dot = n.dot(dir);
        best = v;
      }
    }
    LandmarkBinding b;
    b.ibug_index = i + 1;
    b.vertex = best;
    map.bindings.push_back(b);
  }
  s.input.base = s.base;
  s.input.landmark_map = map;
  s.input.landmarks3d.assign(kNumIbugLandmarks, std::nullopt);
  for (const auto& b : map.bindings) {
    const Eigen::Vector3d p = truth_world.row(b.vertex);
    s.input.landmarks3d[b.ibug_index - 1] =
        p + 0.002 * h * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
  }
  // Two gross landmark outliers.
  *s.input.landmarks3d[30] += Eigen::Vector3d(0.2 * h, 0, 0);
  *s.input.landmarks3d[40] += Eigen::Vector3d(0, -0.15 * h, 0.1 * h);

  // Cameras: 5 views on an arc at 3 head heights, looking at the head.
  const Eigen::Vector3d center = truth_world.colwise().mean();
  const Eigen::Vector3d forward = w.rotation * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d up = w.rotation * Eigen::Vector3d::UnitY();
  for (int k = 0; k < 5; ++k) {
    const double yaw = (-40.0 + 20.0 * k) * M_PI / 180.0;
    const Eigen::Vector3d eye = center + 3 * h * (Eigen::AngleAxisd(yaw, up) * forward);
    const Eigen::Vector3d z = (center - eye).normalized();
    const Eigen::Vector3d x = z.cross(up).normalized() * -1.0;  // image x to the right
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d r;
    r.row(0) = x;
    r.row(1) = y;
    r.row(2) = z;
    CalibrationView view;
    view.name = "view" + std::to_string(k) + ".png";
    view.registered = true;
    view.width = view.height = 1000;
    view.fx = view.fy = 1500;
    view.cx = view.cy = 499.5;
    view.camera_from_world.topLeftCorner<3, 3>() = r;
    view.camera_from_world.topRightCorner<3, 1>() = -r * eye;
    view.landmarks.assign(kNumIbugLandmarks, std::nullopt);
    for (const auto& b : map.bindings) {
      const Eigen::Vector3d p = truth_world.row(b.vertex);
      const Eigen::Vector2d px = view.Project(p) + 0.5 * Eigen::Vector2d(gauss(rng), gauss(rng));
      view.landmarks[b.ibug_index - 1] = Eigen::Vector3d(px.x(), px.y(), 0.9);
    }
    s.input.views.push_back(view);
  }

  // Points on the front of the truth surface (the face region).
  s.front.assign(s.base.num_vertices(), false);
  for (int v = 0; v < s.base.num_vertices(); ++v) {
    const Eigen::Vector3d d = s.base.vertices.row(v);
    s.front[v] = d.z() > 30 && std::abs(d.y()) < 80;
  }
  std::vector<int> front_faces;
  for (int f = 0; f < s.base.num_faces(); ++f) {
    if (s.front[s.base.faces(f, 0)] && s.front[s.base.faces(f, 1)] && s.front[s.base.faces(f, 2)]) {
      front_faces.push_back(f);
    }
  }
  std::vector<Eigen::Vector3d> points;
  std::uniform_int_distribution<int> pick(0, static_cast<int>(front_faces.size()) - 1);
  for (int j = 0; j < num_points; ++j) {
    const int f = front_faces[pick(rng)];
    double a = uniform(rng), b = uniform(rng);
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    const Eigen::Vector3d p = (1 - a - b) * truth_world.row(s.base.faces(f, 0)).transpose() +
                              a * truth_world.row(s.base.faces(f, 1)).transpose() +
                              b * truth_world.row(s.base.faces(f, 2)).transpose();
    points.push_back(p + 0.001 * h * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
  }
  // 10% outliers around the head and a background wall behind it.
  for (int j = 0; j < num_points / 10; ++j) {
    points.push_back(
        center +
        h * Eigen::Vector3d(uniform(rng) - 0.5, uniform(rng) - 0.5, uniform(rng) - 0.5) * 1.5);
  }
  for (int j = 0; j < num_points / 5; ++j) {
    points.push_back(center - 1.5 * h * forward + h * (uniform(rng) - 0.5) * 2 * up +
                     h * (uniform(rng) - 0.5) * 2 * up.cross(forward));
  }
  s.input.points.resize(3, points.size());
  for (size_t j = 0; j < points.size(); ++j) s.input.points.col(j) = points[j];
  return s;
}

// The mask of a mesh seen by `view`: every pixel centre inside a projected
// triangle (the outline a renderer would draw).
inline std::vector<uint8_t> RasterizeMask(const Vertices& world, const Faces& faces,
                                          const CalibrationView& view) {
  std::vector<uint8_t> mask(static_cast<size_t>(view.width) * view.height, 0);
  for (int f = 0; f < faces.rows(); ++f) {
    Eigen::Vector2d p[3];
    for (int k = 0; k < 3; ++k) p[k] = view.Project(world.row(faces(f, k)).transpose());
    const double det =
        (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[2] - p[0]).x() * (p[1] - p[0]).y();
    if (std::abs(det) < 1e-12) continue;
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()}))));
    const int x1 = std::min(view.width - 1,
                            static_cast<int>(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()}))));
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()}))));
    const int y1 = std::min(view.height - 1,
                            static_cast<int>(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q(x, y);
        const Eigen::Vector2d d = q - p[0];
        const double u = (d.x() * (p[2] - p[0]).y() - (p[2] - p[0]).x() * d.y()) / det;
        const double v = ((p[1] - p[0]).x() * d.y() - d.x() * (p[1] - p[0]).y()) / det;
        if (u >= 0 && v >= 0 && u + v <= 1) mask[static_cast<size_t>(y) * view.width + x] = 255;
      }
    }
  }
  return mask;
}

inline double RotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

// RMSE of C against the truth on the data-covered region, in world space
// (through each one's own similarity), relative to the head height.
// With `front` false: on the rest of the head (no SfM points there).
inline double RmseRel(const Scene& s, const CalibrationResult& r, bool front = true) {
  const Vertices c = r.world_from_model.Apply(r.calibrated.vertices);
  const Vertices t = s.world_from_model.Apply(s.truth_model.vertices);
  double sum = 0;
  int n = 0;
  for (int v = 0; v < c.rows(); ++v) {
    if (s.front[v] != front) continue;
    sum += (c.row(v) - t.row(v)).squaredNorm();
    ++n;
  }
  return std::sqrt(sum / n) / (210.0 * s.world_from_model.scale);
}

}  // namespace test_scene
}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_CALIBRATE_TEST_SCENE_H_
