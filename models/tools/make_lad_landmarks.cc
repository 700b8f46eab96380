// Picks the 68 iBUG landmarks on the LAD head (avatar_head.llm) from its
// geometry, once; the result is stored as configs/lad_landmarks.json.
//   headfit_make_lad_landmarks AVATAR_LAD.xml OUT.json
// LAD frame: +x forward, +y the avatar's left, +z up, metres. The frontal
// view is the (y, z) plane. The eye corners and inner lip points come from
// the eye and mouth openings (boundary loops after welding seams); the
// nose ridge, lips and chin from the midline profile; the jaw contour from
// the frontal silhouette. The subject's right side (-y) is picked and the
// left side is its exact mirror image, so the map is symmetric.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <numeric>
#include <set>
#include <vector>

#include "core/error.h"
#include "models/lad_model.h"
#include "models/landmarks_io.h"
#include "models/llm_reader.h"

namespace headfit {
namespace {

using Vec3 = Eigen::Vector3d;

constexpr int kNoseTip = 454;  // spec section 1
constexpr int kChin = 62;      // spec section 10.1
constexpr double kSameTol = 1e-5;

struct Head {
  std::vector<Vec3> v;
  std::vector<int> weld;
  std::vector<std::vector<int>> loops;  // boundary loops (welded ids)
};

int Mirror(const Head& h, int i) {
  const Vec3 target(h.v[i].x(), -h.v[i].y(), h.v[i].z());
  int best = -1;
  double best_d = 1e300;
  for (size_t j = 0; j < h.v.size(); ++j) {
    const double d = (h.v[j] - target).norm();
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(j);
    }
  }
  if (best_d > kSameTol) throw StageError("vertex " + std::to_string(i) + " has no mirror");
  return best;
}

// Frontal-view nearest vertex among those with x > min_x (and on the
// midline when y == 0).
int Nearest(const Head& h, double y, double z, double min_x) {
  int best = -1;
  double best_d = 1e300;
  for (size_t i = 0; i < h.v.size(); ++i) {
    if (h.weld[i] != static_cast<int>(i) || h.v[i].x() < min_x) continue;
    if (y == 0.0 && std::abs(h.v[i].y()) > kSameTol) continue;
    const double d = std::hypot(h.v[i].y() - y, h.v[i].z() - z);
    if (d < best_d - 1e-12 || (std::abs(d - best_d) <= 1e-12 && h.v[i].x() > h.v[best].x())) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// `positions`: the neutral head (the raw file mesh has the mouth open; the
// neutral closes it, and photos show closed mouths).
Head Build(const LlmMesh& mesh, const Vertices& positions) {
  Head h;
  const int n = static_cast<int>(mesh.positions.rows());
  for (int i = 0; i < n; ++i) h.v.push_back(positions.row(i).transpose());
  h.weld.resize(n);
  std::iota(h.weld.begin(), h.weld.end(), 0);
  for (const auto& [src, dst] : mesh.remaps) {
    const int a = std::min(h.weld[src], h.weld[dst]);
    h.weld[src] = a;
    h.weld[dst] = a;
  }
  for (int i = 0; i < n; ++i) h.weld[i] = h.weld[h.weld[i]];
  std::map<std::pair<int, int>, int> edges;  // directed welded edge counts
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = h.weld[mesh.faces(f, c)];
      const int b = h.weld[mesh.faces(f, (c + 1) % 3)];
      edges[{a, b}]++;
    }
  }
  std::map<int, int> next;
  for (const auto& [e, count] : edges) {
    if (!edges.count({e.second, e.first})) next[e.first] = e.second;
  }
  std::set<int> seen;
  for (const auto& [start, unused] : next) {
    if (seen.count(start)) continue;
    std::vector<int> loop;
    for (int at = start; !seen.count(at); at = next.at(at)) {
      seen.insert(at);
      loop.push_back(at);
    }
    h.loops.push_back(loop);
  }
  return h;
}

Vec3 Centroid(const Head& h, const std::vector<int>& loop) {
  Vec3 c = Vec3::Zero();
  for (int i : loop) c += h.v[i];
  return c / static_cast<double>(loop.size());
}

LandmarkMap Pick(const Head& h) {
  // Openings: the right eye (y < 0, above the nose tip) and the mouth
  // (near the midline, below the nose tip).
  const double tip_z = h.v[kNoseTip].z();
  const std::vector<int>* right_eye = nullptr;
  std::vector<int> mouth;
  for (const auto& loop : h.loops) {
    const Vec3 c = Centroid(h, loop);
    if (c.z() > tip_z && c.y() < -0.01 && c.x() > 0.05) right_eye = &loop;
    if (c.z() < tip_z && c.z() > h.v[kChin].z() && std::abs(c.y()) < 0.01 && c.x() > 0.05) {
      mouth.insert(mouth.end(), loop.begin(), loop.end());
    }
  }
  if (!right_eye || mouth.empty()) throw StageError("eye or mouth opening not found");
  std::map<int, int> lm;  // ibug -> vertex (right side and midline)

  // Eye: corners at the lateral extremes, lids at thirds.
  const auto& eye = *right_eye;
  const int outer = *std::min_element(eye.begin(), eye.end(),
                                      [&](int a, int b) { return h.v[a].y() < h.v[b].y(); });
  const int inner = *std::max_element(eye.begin(), eye.end(),
                                      [&](int a, int b) { return h.v[a].y() < h.v[b].y(); });
  const double y0 = h.v[outer].y();
  const double y1 = h.v[inner].y();
  const double zc = 0.5 * (h.v[outer].z() + h.v[inner].z());
  auto lid = [&](double t, bool upper) {
    int best = -1;
    double best_d = 1e300;
    for (int i : eye) {
      if ((h.v[i].z() > zc) != upper || i == outer || i == inner) continue;
      const double d = std::abs(h.v[i].y() - (y0 + t * (y1 - y0)));
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    return best;
  };
  lm[37] = outer;
  lm[38] = lid(1.0 / 3, true);
  lm[39] = lid(2.0 / 3, true);
  lm[40] = inner;
  lm[41] = lid(2.0 / 3, false);
  lm[42] = lid(1.0 / 3, false);
  const double eye_z = zc;
  const double front_x = h.v[kNoseTip].x() - 0.06;

  // Brows: an arc above the eye.
  for (int j = 0; j < 5; ++j) {
    const double t = j / 4.0;
    const double y = (y0 - 0.006) + t * (y1 + 0.004 - (y0 - 0.006));
    const double z = eye_z + 0.017 + 0.004 * std::sin(M_PI * (0.3 + 0.7 * t));
    lm[18 + j] = Nearest(h, y, z, front_x);
  }

  // Nose ridge from eye level to the tip, on the midline.
  lm[31] = kNoseTip;
  for (int j = 0; j < 3; ++j) {
    lm[28 + j] = Nearest(h, 0.0, eye_z + (tip_z - eye_z) * j / 3.0, front_x);
  }
  // Mouth opening: corners and the inner lip midline.
  const int corner = *std::min_element(mouth.begin(), mouth.end(),
                                       [&](int a, int b) { return h.v[a].y() < h.v[b].y(); });
  // The lips meet at the corners' height in the neutral (closed) mouth;
  // the opening's own midline points lie inside the mouth, so the inner lip
  // points are taken at the corners' height on the front surface.
  const double mouth_z = h.v[corner].z();
  const int upper_inner = Nearest(h, 0.0, mouth_z + 0.0015, front_x);
  const int lower_inner = Nearest(h, 0.0, mouth_z - 0.0015, front_x);
  const double upper_inner_z = mouth_z;
  const double lower_inner_z = mouth_z;
  // Subnasale: the deepest midline point between the tip and the mouth.
  int subnasale = -1;
  for (size_t i = 0; i < h.v.size(); ++i) {
    if (std::abs(h.v[i].y()) > kSameTol || h.v[i].x() < front_x) continue;
    if (h.v[i].z() >= tip_z - 0.004 || h.v[i].z() <= tip_z - 0.022) continue;
    if (subnasale < 0 || h.v[i].x() < h.v[subnasale].x()) subnasale = static_cast<int>(i);
  }
  lm[34] = subnasale;
  const double sub_z = h.v[subnasale].z();
  lm[32] = Nearest(h, -0.016, sub_z + 0.004, front_x);
  lm[33] = Nearest(h, -0.008, sub_z + 0.001, front_x);
  const double cy = h.v[corner].y();
  const double top_z = upper_inner_z + 0.45 * (sub_z - upper_inner_z);
  const double bottom_z = lower_inner_z - 0.011;
  lm[49] = Nearest(h, cy - 0.002, mouth_z, front_x);
  lm[50] = Nearest(h, 0.6 * cy, mouth_z + 0.75 * (top_z - mouth_z), front_x);
  lm[51] = Nearest(h, 0.25 * cy, top_z, front_x);
  lm[52] = Nearest(h, 0.0, top_z - 0.001, front_x);
  lm[58] = Nearest(h, 0.0, bottom_z, front_x);
  lm[59] = Nearest(h, 0.3 * cy, bottom_z + 0.001, front_x);
  lm[60] = Nearest(h, 0.65 * cy, mouth_z + 0.7 * (bottom_z - mouth_z), front_x);
  lm[61] = corner;
  lm[62] = Nearest(h, 0.45 * cy, upper_inner_z, front_x);
  lm[63] = upper_inner;
  lm[67] = lower_inner;
  lm[68] = Nearest(h, 0.45 * cy, lower_inner_z, front_x);

  // Jaw contour: the frontal silhouette of the face below eye level.
  const double chin_z = h.v[kChin].z();
  const double cz = tip_z;
  for (int j = 1; j <= 8; ++j) {
    const double angle = (165.0 + (j - 1) * (105.0 / 8.0)) * M_PI / 180.0;
    const double dy = std::cos(angle);
    const double dz = std::sin(angle);
    int best = -1;
    double best_r = -1;
    for (size_t i = 0; i < h.v.size(); ++i) {
      if (h.weld[i] != static_cast<int>(i) || h.v[i].x() < 0.03 || h.v[i].z() < chin_z - 0.002) {
        continue;
      }
      const double qy = h.v[i].y();
      const double qz = h.v[i].z() - cz;
      const double along = qy * dy + qz * dz;
      if (along <= 0 || std::abs(qy * dz - qz * dy) > 0.004) continue;
      if (along > best_r) {
        best_r = along;
        best = static_cast<int>(i);
      }
    }
    lm[j] = best;
  }
  lm[9] = kChin;

  LandmarkMap map;
  std::map<int, int> all;
  for (const auto& [ibug, vertex] : lm) {
    if (vertex < 0) throw StageError("landmark " + std::to_string(ibug) + " not found");
    all[ibug] = vertex;
    const int partner = IbugMirror(ibug);
    if (partner != ibug) all[partner] = Mirror(h, vertex);
  }
  for (const auto& [ibug, vertex] : all) {
    if (IbugMirror(ibug) == ibug && std::abs(h.v[vertex].y()) > kSameTol) {
      throw StageError("midline landmark " + std::to_string(ibug) + " is off the midline");
    }
    LandmarkBinding b;
    b.ibug_index = ibug;
    b.vertex = vertex;
    map.bindings.push_back(b);
  }
  if (map.bindings.size() != 68) throw StageError("expected 68 landmarks");
  return map;
}

}  // namespace
}  // namespace headfit

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: headfit_make_lad_landmarks AVATAR_LAD.xml OUT.json\n";
    return 2;
  }
  try {
    const auto model = headfit::LadModel::Load(argv[1], {});
    const headfit::Vertices neutral = model->Evaluate(model->NeutralAlpha());
    headfit::WriteLandmarkMap(argv[2], headfit::Pick(headfit::Build(model->llm(), neutral)));
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
