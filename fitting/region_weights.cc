#include "fitting/region_weights.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace headfit {
namespace {

struct LandmarkGroup {
  const char* name;
  int first;  // iBUG index, 1-based, inclusive
  int last;
};

constexpr LandmarkGroup kGroups[] = {
    {"jaw", 1, 17}, {"brows", 18, 27}, {"nose", 28, 36}, {"eyes", 37, 48}, {"mouth", 49, 68},
};
constexpr const char* kBack = "back";

std::string OptionKey(const std::string& region) { return "fit.region_weights." + region; }

// 1 at t <= 0, 0 at t >= 1, C1-smooth in between.
double SmoothFall(double t) {
  if (t <= 0.0) return 1.0;
  if (t >= 1.0) return 0.0;
  return 1.0 - t * t * (3.0 - 2.0 * t);
}

std::string KnownList() {
  std::string s;
  for (const std::string& name : RegionNames()) s += (s.empty() ? "" : ", ") + name;
  return s;
}

}  // namespace

std::map<int, Eigen::Vector3d> LandmarkPositions(const HeadModel& model,
                                                 const Vertices& base_vertices) {
  std::map<int, Eigen::Vector3d> out;
  const LandmarkMap& map = model.Landmarks();
  const Faces& faces = model.GetFaces();
  for (const LandmarkBinding& b : map.bindings) {
    const bool vertex_ok = b.vertex >= 0 && b.vertex < base_vertices.rows();
    const bool face_ok = b.face >= 0 && b.face < faces.rows();
    if (!vertex_ok && !face_ok) continue;
    out[b.ibug_index] = map.Position(b, base_vertices, faces);
  }
  return out;
}

double HeadHeight(const HeadModel& model, const Vertices& base_vertices) {
  if (base_vertices.rows() == 0) return 0.0;
  const Eigen::VectorXd height_coord = base_vertices * model.Frame().up.normalized();
  return height_coord.maxCoeff() - height_coord.minCoeff();
}

const std::vector<std::string>& RegionNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const LandmarkGroup& g : kGroups) n.push_back(g.name);
    n.push_back(kBack);
    return n;
  }();
  return names;
}

bool RegionWeightsActive(const std::map<std::string, double>& region_weights) {
  return std::any_of(region_weights.begin(), region_weights.end(),
                     [](const auto& item) { return item.second != 1.0; });
}

void CheckRegionWeights(const std::map<std::string, double>& region_weights) {
  const auto& names = RegionNames();
  for (const auto& [name, weight] : region_weights) {
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      throw InputError("option '" + OptionKey(name) + "': unknown region \"" + name +
                       "\" (known: " + KnownList() + ")");
    }
    if (!std::isfinite(weight) || weight < 0.0) {
      throw InputError("option '" + OptionKey(name) + "': must be a finite number >= 0");
    }
  }
}

Eigen::VectorXd RegionWeightFactors(const HeadModel& model, const Vertices& base_vertices,
                                    const std::map<std::string, double>& region_weights,
                                    double radius, double falloff) {
  CheckRegionWeights(region_weights);
  const Eigen::Index n = base_vertices.rows();
  Eigen::VectorXd factor = Eigen::VectorXd::Ones(n);
  if (!RegionWeightsActive(region_weights) || n == 0) return factor;

  const ModelFrame& frame = model.Frame();
  const double head_height = HeadHeight(model, base_vertices);
  if (!(head_height > 0.0)) {
    throw InputError("option 'fit.region_weights': model " + model.Name() +
                     " has no extent along its up axis");
  }
  const double core = radius * head_height;
  const double fade = falloff * head_height;
  const std::map<int, Eigen::Vector3d> landmarks = LandmarkPositions(model, base_vertices);
  // A weighted region needs its landmarks: fitting without the requested
  // emphasis would silently ignore the user's setting.
  auto binds_any = [&](int first, int last) {
    for (int k = first; k <= last; ++k) {
      if (landmarks.count(k) > 0) return true;
    }
    return false;
  };

  for (const LandmarkGroup& g : kGroups) {
    const auto it = region_weights.find(g.name);
    if (it == region_weights.end() || it->second == 1.0) continue;
    if (!binds_any(g.first, g.last)) {
      throw InputError("option '" + OptionKey(g.name) + "': model " + model.Name() +
                       " binds none of the landmarks " + std::to_string(g.first) + "-" +
                       std::to_string(g.last) + " that define region \"" + g.name + "\"");
    }
    std::vector<Eigen::Vector3d> points;
    for (int k = g.first; k <= g.last; ++k) {
      const auto p = landmarks.find(k);
      if (p != landmarks.end()) points.push_back(p->second);
    }
    const double w = it->second;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d v = base_vertices.row(i).transpose();
      double d2 = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3d& p : points) d2 = std::min(d2, (v - p).squaredNorm());
      const double d = std::sqrt(d2);
      double m = 0.0;
      if (d <= core) {
        m = 1.0;
      } else if (fade > 0.0) {
        m = SmoothFall((d - core) / fade);
      }
      factor[i] *= 1.0 + m * (w - 1.0);
    }
  }

  const auto back = region_weights.find(kBack);
  if (back != region_weights.end() && back->second != 1.0) {
    const auto left = landmarks.find(1);
    const auto right = landmarks.find(17);
    if (left == landmarks.end() || right == landmarks.end()) {
      throw InputError("option '" + OptionKey(kBack) + "': model " + model.Name() +
                       " does not bind landmarks 1 and 17, which place region \"back\"");
    }
    const Eigen::Vector3d forward = frame.forward.normalized();
    const Eigen::Vector3d anchor = 0.5 * (left->second + right->second);
    const double w = back->second;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double behind = (anchor - base_vertices.row(i).transpose()).dot(forward);
      double m = 0.0;
      if (behind > 0.0) m = fade > 0.0 ? 1.0 - SmoothFall(behind / fade) : 1.0;
      factor[i] *= 1.0 + m * (w - 1.0);
    }
  }
  return factor;
}

}  // namespace headfit
