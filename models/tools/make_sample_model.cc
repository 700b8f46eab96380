// Writes the shipped sample model (sample_data/model/) deterministically:
//   headfit_make_sample_model OUT_DIR
// A synthetic head in millimetres (up +y, forward +z): a geodesic sphere
// (closed and manifold by construction, denser on the face) pushed out
// radially to a star-shaped head solid, with the face carved by compact
// smooth bumps. Each parameter is a compact, smooth displacement field
// (a bump window times an affine field), so its target lists only the
// vertices it moves. Same binary, same bytes: the test regenerates and
// compares.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/file_util.h"
#include "models/landmarks_io.h"
#include "models/linear_morphs.h"
#include "models/morph_model.h"

namespace headfit {
namespace {

using Vec3 = Eigen::Vector3d;

// Geodesic frequency and the front-ward zoom of the vertex distribution.
constexpr int kFrequency = 26;
constexpr double kFrontZoom = 0.55;
// Targets keep vertices moved more than this (mm); coordinates are rounded
// to kCoordDecimals so the model files stay small.
constexpr double kTargetThreshold = 1e-3;
constexpr int kCoordDecimals = 4;

double SmoothStep(double x, double edge0, double edge1) {
  double t = std::clamp((x - edge0) / (edge1 - edge0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Compact C2 bump: (1 - d^2)^3 inside the unit ball, 0 outside.
double Bump(double d2) {
  if (d2 >= 1.0) return 0.0;
  const double s = 1.0 - d2;
  return s * s * s;
}
double Bump2(double x, double y, double cx, double cy, double rx, double ry) {
  const double dx = (x - cx) / rx;
  const double dy = (y - cy) / ry;
  return Bump(dx * dx + dy * dy);
}
double Bump3(const Vec3& p, const Vec3& c, const Vec3& r) {
  const Vec3 d = (p - c).cwiseQuotient(r);
  return Bump(d.squaredNorm());
}

// ---- the sphere -------------------------------------------------------------

void Geodesic(int n, std::vector<Vec3>* points, std::vector<std::array<int, 3>>* faces) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  const std::vector<Vec3> ico = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                                 {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                                 {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  const int ico_faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  // A grid point is keyed by its corner weights, sorted by corner id, so the
  // points on shared edges and corners are created once.
  std::map<std::vector<std::pair<int, int>>, int> index_of;
  auto point = [&](const int corner[3], int i, int j, int k) {
    std::vector<std::pair<int, int>> key;
    const int w[3] = {i, j, k};
    for (int c = 0; c < 3; ++c) {
      if (w[c] > 0) key.emplace_back(corner[c], w[c]);
    }
    std::sort(key.begin(), key.end());
    auto it = index_of.find(key);
    if (it != index_of.end()) return it->second;
    Vec3 p = Vec3::Zero();
    for (const auto& [c, weight] : key) p += weight * ico[static_cast<size_t>(c)];
    points->push_back(p.normalized());
    const int id = static_cast<int>(points->size()) - 1;
    index_of.emplace(key, id);
    return id;
  };
  for (const auto& f : ico_faces) {
    // Rows i = weight of corner 0 decreasing; within a row j = weight of corner 1.
    auto at = [&](int a, int b) { return point(f, n - a - b, a, b); };
    for (int a = 0; a < n; ++a) {
      for (int b = 0; a + b < n; ++b) {
        faces->push_back({at(a, b), at(a + 1, b), at(a, b + 1)});
        if (a + b + 2 <= n) faces->push_back({at(a + 1, b), at(a + 1, b + 1), at(a, b + 1)});
      }
    }
  }
}

// Moves sphere points toward +z (a Moebius zoom through the stereographic
// projection from -z), so the face gets smaller triangles than the back.
Vec3 ZoomToFront(const Vec3& u) {
  const double denom = 1.0 + u.z();
  if (denom < 1e-12) return u;
  const double qx = kFrontZoom * u.x() / denom;
  const double qy = kFrontZoom * u.y() / denom;
  const double q2 = qx * qx + qy * qy;
  return Vec3(2 * qx / (1 + q2), 2 * qy / (1 + q2), (1 - q2) / (1 + q2));
}

// ---- the head solid ----------------------------------------------------------

// Radial distance from the origin to the surface of a convex solid along u,
// by bisection on its inside test (exactly one crossing for convex solids
// containing the origin).
template <typename Inside>
double RayDistance(const Vec3& u, Inside inside) {
  double lo = 0.0;
  double hi = 400.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (inside(mid * u) ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Cranium and face: an ellipsoid whose lower half narrows into a jaw.
bool InsideSkull(const Vec3& p) {
  const double a_top = 76.0;
  const double jaw = SmoothStep(-p.y(), 15.0, 100.0);  // 0 above, 1 at the chin
  const double front = SmoothStep(p.z(), -30.0, 40.0);
  const double a = a_top * (1.0 - 0.36 * jaw * front - 0.12 * jaw * (1.0 - front));
  const double b = p.y() > 0 ? 110.0 : 106.0;
  const double c = p.z() > 0 ? 97.0 - 8.0 * jaw : 102.0 - 25.0 * jaw;
  const double x = p.x() / a;
  const double y = p.y() / b;
  const double z = p.z() / c;
  return x * x + y * y + z * z <= 1.0;
}

// A short neck stub: a rounded cylinder under the head.
bool InsideNeck(const Vec3& p) {
  const double rho = std::hypot(p.x() / 1.05, p.z() + 22.0) / 50.0;
  const double h = (p.y() + 65.0) / 60.0;
  return std::pow(rho, 6.0) + std::pow(std::abs(h), 6.0) <= 1.0;
}

// `on_skull` says whether the skull (not the neck) forms the surface there.
double BaseRadius(const Vec3& u, bool* on_skull) {
  const double r1 = RayDistance(u, InsideSkull);
  const double r2 = RayDistance(u, InsideNeck);
  *on_skull = r1 >= r2;
  // Smooth union of the two star-shaped solids.
  constexpr double kP = 10.0;
  return std::pow(std::pow(r1, kP) + std::pow(r2, kP), 1.0 / kP);
}

// The face relief as an outward radial offset (mm) at a point p0 of the
// plain solid.
double FaceRelief(const Vec3& p0) {
  const double x = p0.x();
  const double y = p0.y();
  const double ax = std::abs(x);
  const double face = SmoothStep(p0.z(), 15.0, 55.0);
  double h = 0.0;
  // Brow ridge and glabella.
  h += 8.0 * Bump2(ax, y, 31, 25, 26, 9);
  h += 3.0 * Bump2(x, y, 0, 21, 12, 9);
  // Eye sockets with the eyeballs inside them.
  h -= 15.0 * Bump2(ax, y, 32, 9, 21, 15);
  h += 9.0 * Bump2(ax, y, 32, 8.5, 12, 7.5);
  // Upper eyelid fold.
  h += 1.2 * Bump2(ax, y, 32, 14.5, 13, 3);
  // Nose: a ridge rising from the bridge to the tip, then the alae.
  if (y < 22 && y > -40) {
    const double t = std::clamp((20.0 - y) / 48.0, 0.0, 1.0);
    double height = 3.0 + 19.0 * std::pow(t, 1.6);
    if (y < -28) height *= 1.0 - SmoothStep(-28.0 - y, 0.0, 11.0);
    height *= SmoothStep(22.0 - y, 0.0, 6.0);
    const double half_width = 8.0 + 8.0 * t;
    const double q = x / half_width;
    if (q * q < 1.0) h += height * (1 - q * q) * (1 - q * q);
  }
  h += 8.0 * Bump2(ax, y, 15, -29, 8, 7);
  h -= 3.0 * Bump2(ax, y, 7, -37, 4, 2.6);
  // Cheekbones and the hollow of the cheeks.
  h += 6.0 * Bump2(ax, y, 47, -8, 22, 14);
  h -= 1.5 * Bump2(ax, y, 42, -46, 18, 16);
  // Mouth: the muzzle, both lips, the line between them and the corners.
  h += 10.0 * Bump2(x, y, 0, -58, 38, 26);
  h += 5.0 * Bump2(x, y, 0, -50.5, 26, 6.5);
  h += 5.5 * Bump2(x, y, 0, -61, 22, 6.5);
  h -= 3.5 * Bump2(x, y, 0, -55.5, 26, 2.4);
  h -= 2.0 * Bump2(ax, y, 26, -56, 5, 5);
  h -= 1.5 * Bump2(x, y, 0, -45, 4, 5);  // philtrum
  // Chin and the groove above it.
  h += 7.0 * Bump2(x, y, 0, -88, 21, 15);
  h -= 3.0 * Bump2(x, y, 0, -72, 18, 5);
  h *= face;
  // Ears on the sides, with a hollow concha.
  const double side = SmoothStep(ax, 55.0, 70.0);
  double ear = 17.0 * Bump2(p0.z(), y, -8, 0, 14, 30);
  ear -= 7.0 * Bump2(p0.z(), y, -5, -4, 7, 10);
  h += side * ear;
  return h;
}

// ---- parameters -------------------------------------------------------------

// A displacement field: window(p) * (linear * (p - center) + offset),
// optionally mirrored to the other side (x -> -x).
struct Field {
  Vec3 center;
  Vec3 radii;
  Eigen::Matrix3d linear = Eigen::Matrix3d::Zero();
  Vec3 offset = Vec3::Zero();
  bool mirrored = false;
};

struct ParamSpec {
  std::string name;
  double min = -1.0;
  double max = 1.0;
  std::vector<Field> positive;  // v > 0 (or both sides when negative empty)
  std::vector<Field> negative;  // v < 0, weight |v|; empty = one target
};

Eigen::Matrix3d Diag(double sx, double sy, double sz) { return Vec3(sx, sy, sz).asDiagonal(); }

Field Region(Vec3 c, Vec3 r, Vec3 offset, bool mirrored = false) {
  Field f;
  f.center = c;
  f.radii = r;
  f.offset = offset;
  f.mirrored = mirrored;
  return f;
}
Field Scale(Vec3 c, Vec3 r, Eigen::Matrix3d linear, bool mirrored = false) {
  Field f;
  f.center = c;
  f.radii = r;
  f.linear = linear;
  f.mirrored = mirrored;
  return f;
}

Vec3 FieldAt(const Field& f, const Vec3& p) {
  Vec3 d = Vec3::Zero();
  const double w = Bump3(p, f.center, f.radii);
  if (w > 0) d += w * (f.linear * (p - f.center) + f.offset);
  if (f.mirrored) {
    const Eigen::Matrix3d m = Diag(-1, 1, 1);
    const Vec3 q = m * p;  // evaluate in the mirror image, then mirror back
    const double wm = Bump3(q, f.center, f.radii);
    if (wm > 0) d += m * (wm * (f.linear * (q - f.center) + f.offset));
  }
  return d;
}

std::vector<ParamSpec> Params() {
  const double kBig = 1e6;  // radius that makes a window global along an axis
  std::vector<ParamSpec> specs;
  auto add = [&](std::string name, std::vector<Field> pos, std::vector<Field> neg = {},
                 double min = -1.0, double max = 1.0) {
    specs.push_back({std::move(name), min, max, std::move(pos), std::move(neg)});
  };
  const Vec3 eye(32, 9, 82);
  const Vec3 eye_r(20, 15, 30);
  // Whole-head proportions.
  add("head-width", {Scale({0, 0, 0}, {kBig, 150, kBig}, Diag(0.07, 0, 0))});
  add("head-length", {Scale({0, 40, -120}, {kBig, 140, 150}, Diag(0, 0, 0.08))});
  add("head-height", {Region({0, 120, -10}, {kBig, 90, kBig}, {0, 9, 0})});
  add("forehead-height", {Region({0, 60, 80}, {70, 40, 60}, {0, 7, 0})});
  add("forehead-slant", {Region({0, 75, 70}, {80, 45, 60}, {0, 0, -9})}, {}, 0.0, 1.0);
  add("brow-ridge", {Region({30, 25, 85}, {28, 12, 30}, {0, 0, 4}, true)});
  add("brow-height", {Region({30, 24, 85}, {26, 14, 30}, {0, 4, 0}, true)});
  // Eyes.
  add("eye-size", {Scale(eye, eye_r, Diag(0.16, 0.16, 0), true)});
  add("eye-spacing", {Region(eye, {22, 16, 30}, {4, 0, 0}, true)});
  {
    Eigen::Matrix3d rot = Eigen::Matrix3d::Zero();
    rot(0, 1) = -0.18;  // small rotation about z: outer corner up
    rot(1, 0) = 0.18;
    add("eye-slant", {Scale(eye, eye_r, rot, true)});
  }
  add("eye-height", {Region(eye, {22, 18, 30}, {0, 4, 0}, true)});
  add("eye-depth", {Region(eye, {22, 18, 30}, {0, 0, -4}, true)});
  // Nose.
  add("nose-length", {Region({0, -27, 112}, {22, 16, 30}, {0, -5, 1.5})});
  add("nose-width", {Scale({0, -22, 105}, {30, 26, 40}, Diag(0.25, 0, 0))});
  add("nose-bridge", {Region({0, 2, 100}, {13, 18, 25}, {0, 0, 4})});
  add("nose-tip", {Region({0, -28, 118}, {13, 10, 20}, {0, 0, 5})});
  add("nose-tip-angle", {Region({0, -30, 116}, {15, 10, 20}, {0, 3.5, -1})});
  add("nostril-width", {Region({15, -29, 105}, {10, 9, 18}, {4, 0, 0}, true)});
  // A pair: shrink and grow the whole nose (MakeHuman's decr/incr rule).
  add("nose-scale", {Scale({0, -12, 98}, {26, 34, 40}, Diag(0.2, 0.2, 0.2))},
      {Scale({0, -12, 98}, {26, 34, 40}, Diag(-0.15, -0.15, -0.2))});
  // Cheeks.
  add("cheekbone-width", {Region({47, -8, 70}, {22, 18, 35}, {5, 0, 0}, true)});
  add("cheekbone-height", {Region({47, -8, 70}, {22, 18, 35}, {0, 4, 0}, true)});
  add("cheek-fullness", {Region({42, -45, 75}, {20, 20, 35}, {2.5, 0, 3}, true)});
  // Mouth.
  add("mouth-width", {Scale({0, -56, 95}, {36, 15, 30}, Diag(0.2, 0, 0))});
  add("upper-lip-thickness", {Region({0, -50, 100}, {26, 6.5, 25}, {0, 1.5, 2.5})});
  add("lower-lip-thickness", {Region({0, -61, 98}, {24, 7, 25}, {0, -1.5, 2.5})});
  add("mouth-height", {Region({0, -56, 95}, {36, 20, 35}, {0, 4, 0})});
  add("mouth-corners", {Region({26, -56, 85}, {10, 9, 25}, {0, 3.5, 0}, true)},
      {Region({26, -56, 85}, {10, 9, 25}, {0, -3.5, 0}, true)});
  // Chin and jaw.
  // Centred inside the chin (its front is at about (0, -88, 58)): centred
  // 30 mm in front of it, as they once were, they moved it by 0.2-1.6 mm.
  add("chin-height", {Region({0, -94, 50}, {30, 22, 32}, {0, -5, 0})});
  add("chin-width", {Scale({0, -90, 50}, {30, 20, 32}, Diag(0.45, 0, 0))});
  add("chin-depth", {Region({0, -90, 50}, {28, 20, 32}, {0, 0, 5})});
  add("jaw-width", {Region({55, -70, 30}, {30, 35, 60}, {7, 0, 0}, true)});
  add("jaw-angle", {Region({56, -82, 10}, {25, 25, 45}, {4, -5, 0}, true)});
  // Ears.
  add("ear-size", {Scale({78, 0, -8}, {25, 40, 25}, Diag(0, 0.2, 0.2), true)});
  add("ear-angle", {Region({82, 0, -14}, {16, 36, 20}, {7, 0, 0}, true)});
  return specs;
}

SparseDelta MakeTarget(const std::string& name, const std::vector<Field>& fields,
                       const std::vector<Vec3>& vertices) {
  SparseDelta delta;
  delta.name = name;
  for (size_t i = 0; i < vertices.size(); ++i) {
    Vec3 d = Vec3::Zero();
    for (const Field& f : fields) d += FieldAt(f, vertices[i]);
    if (d.norm() > kTargetThreshold) {
      delta.indices.push_back(static_cast<int>(i));
      delta.offsets.push_back(d);
    }
  }
  return delta;
}

// ---- landmarks -----------------------------------------------------------

// The front vertex nearest (in the frontal x-y projection) to a face point.
// A point on the midline (x = 0) binds to a midline vertex, so that the
// map stays exactly mirror-symmetric.
int FrontVertex(const std::vector<Vec3>& v, double x, double y) {
  int best = -1;
  double best_d = 1e300;
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i].z() < 30.0) continue;
    if (x == 0.0 && v[i].x() != 0.0) continue;
    const double d = std::hypot(v[i].x() - x, v[i].y() - y);
    // Among near ties keep the most forward vertex (the visible surface).
    if (d < best_d - 1e-9) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// The frontal-silhouette vertex in a 2D direction from a centre: the face
// point farthest out within a narrow angular wedge.
int SilhouetteVertex(const std::vector<Vec3>& v, const std::vector<bool>& on_skull, double cx,
                     double cy, double angle_deg) {
  const double a = angle_deg * M_PI / 180.0;
  const Eigen::Vector2d dir(std::cos(a), std::sin(a));
  int best = -1;
  double best_r = -1;
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i].z() < 15.0 || !on_skull[i]) continue;
    if (std::abs(dir.x()) < 1e-9 && v[i].x() != 0.0) continue;  // midline point
    const Eigen::Vector2d q(v[i].x() - cx, v[i].y() - cy);
    const double along = q.dot(dir);
    const double across = std::abs(q.x() * dir.y() - q.y() * dir.x());
    if (along <= 0 || across > 3.0) continue;
    if (along > best_r) {
      best_r = along;
      best = static_cast<int>(i);
    }
  }
  return best;
}

LandmarkMap MakeLandmarks(const std::vector<Vec3>& v, const std::vector<bool>& on_skull) {
  std::vector<std::pair<int, int>> pairs;  // (ibug, vertex)
  for (int j = 1; j <= 17; ++j) {
    pairs.emplace_back(j, SilhouetteVertex(v, on_skull, 0, -22, 162.0 + (j - 1) * (216.0 / 16.0)));
  }
  const double brow_x[5] = {-52, -42, -32, -22, -12};
  const double brow_y[5] = {21, 26.5, 28.5, 28, 26};
  for (int j = 0; j < 5; ++j) {
    pairs.emplace_back(18 + j, FrontVertex(v, brow_x[j], brow_y[j]));
    pairs.emplace_back(27 - j, FrontVertex(v, -brow_x[j], brow_y[j]));
  }
  const double bridge_y[4] = {10, -2, -14, -27};
  for (int j = 0; j < 4; ++j) pairs.emplace_back(28 + j, FrontVertex(v, 0, bridge_y[j]));
  const double nostril[5][2] = {{-12, -36}, {-6, -38}, {0, -39}, {6, -38}, {12, -36}};
  for (int j = 0; j < 5; ++j)
    pairs.emplace_back(32 + j, FrontVertex(v, nostril[j][0], nostril[j][1]));
  // Right eye (subject's right, -x): 37 outer corner, 38-39 upper lid,
  // 40 inner corner, 41-42 lower lid; the left eye mirrors it.
  const double eye[6][2] = {{-45, 9}, {-37, 13.5}, {-27, 13.5}, {-19, 9}, {-27, 5}, {-37, 5}};
  const int left_of[6] = {46, 45, 44, 43, 48, 47};
  for (int j = 0; j < 6; ++j) {
    pairs.emplace_back(37 + j, FrontVertex(v, eye[j][0], eye[j][1]));
    pairs.emplace_back(left_of[j], FrontVertex(v, -eye[j][0], eye[j][1]));
  }
  const double outer[12][2] = {{-25, -56}, {-16, -51.5}, {-6, -49},   {0, -49.5},
                               {6, -49},   {16, -51.5},  {25, -56},   {16, -61.5},
                               {6, -64.5}, {0, -65},     {-6, -64.5}, {-16, -61.5}};
  for (int j = 0; j < 12; ++j) pairs.emplace_back(49 + j, FrontVertex(v, outer[j][0], outer[j][1]));
  const double inner[8][2] = {{-20, -56}, {-8, -54.8}, {0, -54.8}, {8, -54.8},
                              {20, -56},  {8, -56.5},  {0, -56.5}, {-8, -56.5}};
  for (int j = 0; j < 8; ++j) pairs.emplace_back(61 + j, FrontVertex(v, inner[j][0], inner[j][1]));
  std::sort(pairs.begin(), pairs.end());
  LandmarkMap map;
  for (const auto& [ibug, vertex] : pairs) {
    if (vertex < 0) throw StageError("landmark " + std::to_string(ibug) + " not found");
    LandmarkBinding b;
    b.ibug_index = ibug;
    b.vertex = vertex;
    map.bindings.push_back(b);
  }
  return map;
}

std::string Fixed(double value) {
  char buffer[64];
  const double scale = std::pow(10.0, kCoordDecimals);
  double rounded = std::round(value * scale) / scale;
  if (rounded == 0.0) rounded = 0.0;  // no "-0.0000"
  std::snprintf(buffer, sizeof(buffer), "%.*f", kCoordDecimals, rounded);
  return buffer;
}

void Run(const std::filesystem::path& out) {
  std::filesystem::create_directories(out / "targets");
  std::vector<Vec3> sphere;
  std::vector<std::array<int, 3>> faces;
  Geodesic(kFrequency, &sphere, &faces);

  std::vector<Vec3> vertices(sphere.size());
  std::vector<bool> on_skull(sphere.size());
  for (size_t i = 0; i < sphere.size(); ++i) {
    const Vec3 u = ZoomToFront(sphere[i]);
    bool skull = false;
    const double r = BaseRadius(u, &skull);
    on_skull[i] = skull;
    const Vec3 p = (r + FaceRelief(r * u)) * u;
    // Round now so that everything below sees exactly what base.obj holds.
    for (int c = 0; c < 3; ++c) vertices[i][c] = std::stod(Fixed(p[c]));
  }

  std::string obj =
      "# headfit sample head (made by headfit_make_sample_model), mm, +y up, +z forward\n";
  for (const Vec3& p : vertices)
    obj += "v " + Fixed(p.x()) + " " + Fixed(p.y()) + " " + Fixed(p.z()) + "\n";
  for (const auto& f : faces) {
    obj += "f " + std::to_string(f[0] + 1) + " " + std::to_string(f[1] + 1) + " " +
           std::to_string(f[2] + 1) + "\n";
  }
  WriteFileAtomic(out / "base.obj", obj);

  Json params = Json::array();
  for (const ParamSpec& spec : Params()) {
    Json p = {{"name", spec.name}, {"min", spec.min}, {"max", spec.max}, {"neutral", 0.0}};
    Json targets = Json::array();
    auto write = [&](const std::string& file, const std::vector<Field>& fields,
                     const std::string& side) {
      const SparseDelta delta = MakeTarget(spec.name, fields, vertices);
      WriteFileAtomic(out / "targets" / file,
                      FormatTarget(delta, "headfit sample model: " + spec.name +
                                              (side.empty() ? "" : " (" + side + ")") +
                                              "\nvertex_index dx dy dz (mm)"));
      Json t = {{"file", "targets/" + file}};
      if (!side.empty()) t["side"] = side;
      targets.push_back(t);
    };
    if (spec.negative.empty()) {
      write(spec.name + ".target", spec.positive, "");
    } else {
      write(spec.name + "-decr.target", spec.negative, "negative");
      write(spec.name + "-incr.target", spec.positive, "positive");
    }
    p["targets"] = targets;
    params.push_back(p);
  }

  // Importance: the face high, the back of the head and the neck low.
  std::string importance = "# per-vertex importance nu (face high, back low)\n";
  for (const Vec3& p : vertices) {
    const double face = SmoothStep(p.z(), 10.0, 60.0) * (1.0 - SmoothStep(p.y(), 55.0, 85.0)) *
                        (1.0 - SmoothStep(-p.y(), 100.0, 112.0));
    const double ear = 0.4 * SmoothStep(std::abs(p.x()), 62.0, 75.0) *
                       (1.0 - SmoothStep(std::abs(p.y()), 30.0, 45.0)) *
                       (1.0 - SmoothStep(-p.z(), 25.0, 40.0));
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "%.3f\n", std::max(0.05 + 0.95 * face, 0.05 + ear));
    importance += buffer;
  }
  WriteFileAtomic(out / "importance.txt", importance);

  WriteLandmarkMap(out / "landmarks.json", MakeLandmarks(vertices, on_skull));

  Json model = {{"format", "headfit-model/1"},
                {"name", "sample"},
                {"description", "Synthetic head made by models/tools/make_sample_model.cc"},
                {"units", "mm"},
                {"base_mesh", "base.obj"},
                {"up", "+y"},
                {"forward", "+z"},
                {"vertices", static_cast<int>(vertices.size())},
                {"landmarks", "landmarks.json"},
                {"importance", "importance.txt"},
                {"params", params}};
  WriteJsonFile(out / "model.json", model);
  std::cerr << "wrote " << out << ": " << vertices.size() << " vertices, " << faces.size()
            << " faces, " << params.size() << " params\n";
}

}  // namespace
}  // namespace headfit

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::cerr << "usage: headfit_make_sample_model OUT_DIR\n"
                 "Writes the deterministic sample head model (sample_data/model).\n";
    return argc == 2 ? 0 : 2;
  }
  try {
    headfit::Run(argv[1]);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
