#include "fitting/test_models.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace headfit::testing {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Grid {
  Mesh mesh;
  std::vector<int> weld;
};

// Ellipsoid band from -75 to +75 degrees latitude; column `segments` is a
// copy of column 0 (the UV seam), welded to it.
Grid MakeGrid(int rings, int segments) {
  Grid g;
  const int cols = segments + 1;
  g.mesh.vertices.resize(rings * cols, 3);
  g.weld.resize(static_cast<size_t>(rings * cols));
  for (int r = 0; r < rings; ++r) {
    const double lat = (-75.0 + 150.0 * r / std::max(1, rings - 1)) * kPi / 180.0;
    for (int c = 0; c < cols; ++c) {
      const double lon = 2.0 * kPi * (c % segments) / segments;
      const int v = r * cols + c;
      g.mesh.vertices.row(v) << 75.0 * std::cos(lat) * std::sin(lon), 100.0 * std::sin(lat),
          90.0 * std::cos(lat) * std::cos(lon);
      g.weld[static_cast<size_t>(v)] = c == segments ? r * cols : v;
    }
  }
  g.mesh.faces.resize(2 * (rings - 1) * segments, 3);
  int f = 0;
  for (int r = 0; r + 1 < rings; ++r) {
    for (int c = 0; c < segments; ++c) {
      const int a = r * cols + c, b = a + 1, d = a + cols, e = d + 1;
      g.mesh.faces.row(f++) << a, b, e;
      g.mesh.faces.row(f++) << a, e, d;
    }
  }
  return g;
}

// A smooth bump of random direction around a random centre touching about
// `fraction` of the vertices; identical on welded copies (a function of the
// position only).
std::vector<Eigen::Triplet<double>> MakeTarget(const Vertices& v, double fraction, double amplitude,
                                               int column, std::mt19937& rng, bool back_only) {
  std::uniform_int_distribution<int> pick(0, static_cast<int>(v.rows()) - 1);
  int centre = pick(rng);
  while (back_only && v(centre, 2) > -20.0) centre = pick(rng);
  const Eigen::RowVector3d p = v.row(centre);
  std::vector<double> d(static_cast<size_t>(v.rows()));
  for (Eigen::Index i = 0; i < v.rows(); ++i) d[i] = (v.row(i) - p).norm();
  std::vector<double> sorted = d;
  const size_t nth =
      std::min(sorted.size() - 1, static_cast<size_t>(fraction * static_cast<double>(v.rows())));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(nth), sorted.end());
  const double radius = std::max(sorted[nth], 1e-9);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d dir(normal(rng), normal(rng), normal(rng));
  dir.normalize();
  std::vector<Eigen::Triplet<double>> out;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    if (d[i] >= radius) continue;
    if (back_only && v(i, 2) > -1.0) continue;
    const double s = d[i] / radius;
    const double fall = amplitude * (1.0 - s * s) * (1.0 - s * s);
    // Mix the outward direction with the random one so targets differ.
    const Eigen::Vector3d outward = v.row(i).transpose().normalized();
    const Eigen::Vector3d disp = fall * (0.6 * outward + 0.8 * dir);
    for (int c = 0; c < 3; ++c) {
      out.emplace_back(static_cast<int>(3 * i + c), column, disp[c]);
    }
  }
  return out;
}

class TestModel : public HeadModel {
 public:
  TestModel(const TestModelSpec& spec, Grid grid) : spec_(spec), grid_(std::move(grid)) {}

  std::string Kind() const override {
    return spec_.kind == TestModelSpec::Kind::kBlackBox ? "command" : "morph";
  }
  std::string Name() const override { return name_; }
  std::filesystem::path Source() const override { return "memory:" + name_; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return grid_.mesh.num_vertices(); }
  const Faces& GetFaces() const override { return grid_.mesh.faces; }
  bool HasJacobian() const override { return spec_.kind != TestModelSpec::Kind::kBlackBox; }
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }
  std::vector<int> WeldMap() const override { return grid_.weld; }

  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const override {
    if (!HasJacobian()) return HeadModel::Jacobian(alpha);
    if (spec_.kind == TestModelSpec::Kind::kLinear) return up_;
    // Piecewise: column k from the piece containing alpha_k; at the kink the
    // piece on the right (the left one at alpha = 1, never the case here).
    Eigen::SparseMatrix<double> j(up_.rows(), up_.cols());
    std::vector<Eigen::Triplet<double>> t;
    for (int k = 0; k < up_.cols(); ++k) {
      const auto& src = alpha[k] >= neutral_[k] ? up_ : down_;
      for (Eigen::SparseMatrix<double>::InnerIterator it(src, k); it; ++it) {
        t.emplace_back(it.row(), k, it.value());
      }
    }
    j.setFromTriplets(t.begin(), t.end());
    return j;
  }

  // Public for the builder.
  TestModelSpec spec_;
  Grid grid_;
  std::string name_;
  std::vector<ParamInfo> params_;
  Eigen::VectorXd neutral_;  // alpha of the base mesh
  Eigen::SparseMatrix<double> up_, down_;
  Eigen::VectorXd importance_;
  LandmarkMap landmarks_;
  ModelFrame frame_;

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    const Eigen::VectorXd d = alpha - neutral_;
    Eigen::VectorXd flat;
    if (spec_.kind == TestModelSpec::Kind::kLinear) {
      flat = up_ * d;
    } else if (spec_.kind == TestModelSpec::Kind::kPiecewise) {
      flat = up_ * d.cwiseMax(0.0) + down_ * d.cwiseMin(0.0);
    } else {
      // Non-linear: each target with a quadratic response, plus a twist of
      // the whole head about the vertical axis driven by parameter 0.
      const Eigen::VectorXd g = d + 0.8 * d.cwiseProduct(d);
      flat = up_ * g;
    }
    Vertices out = grid_.mesh.vertices;
    for (Eigen::Index i = 0; i < out.rows(); ++i) {
      for (int c = 0; c < 3; ++c) out(i, c) += flat[3 * i + c];
    }
    if (spec_.kind == TestModelSpec::Kind::kBlackBox) {
      const double angle = 0.05 * d[0] * d[0] + 0.02 * d[0];
      const double ca = std::cos(angle), sa = std::sin(angle);
      for (Eigen::Index i = 0; i < out.rows(); ++i) {
        const double x = out(i, 0), z = out(i, 2);
        out(i, 0) = ca * x + sa * z;
        out(i, 2) = -sa * x + ca * z;
      }
    }
    return out;
  }
};

}  // namespace

std::unique_ptr<HeadModel> MakeTestModel(const TestModelSpec& spec) {
  auto model = std::make_unique<TestModel>(spec, MakeGrid(spec.rings, spec.segments));
  TestModel& m = *model;
  std::mt19937 rng(spec.seed);
  const Vertices& base = m.grid_.mesh.vertices;
  const double size = 200.0;
  const int k_main = spec.num_params;
  const int k_total = k_main + (spec.zero_weight_back_target ? 1 : 0) +
                      (spec.duplicate_target ? 1 : 0) + (spec.fixed_param ? 1 : 0);
  std::vector<Eigen::Triplet<double>> up, down;
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int k = 0; k < k_main; ++k) {
    // Target amplitudes vary by a factor 3 so the problem is not too uniform.
    const double amp = spec.amplitude * size * (0.5 + uni(rng));
    auto t = MakeTarget(base, spec.support_fraction, amp, k, rng, false);
    up.insert(up.end(), t.begin(), t.end());
    auto t2 = MakeTarget(base, spec.support_fraction, amp, k, rng, false);
    down.insert(down.end(), t2.begin(), t2.end());
  }
  int next = k_main;
  if (spec.zero_weight_back_target) {
    auto t = MakeTarget(base, spec.support_fraction, spec.amplitude * size, next, rng, true);
    up.insert(up.end(), t.begin(), t.end());
    down.insert(down.end(), t.begin(), t.end());
    ++next;
  }
  if (spec.duplicate_target) {
    for (const auto& tr : up) {
      if (tr.col() == 0) up.emplace_back(tr.row(), next, 1.001 * tr.value());
    }
    for (const auto& tr : down) {
      if (tr.col() == 0) down.emplace_back(tr.row(), next, 1.001 * tr.value());
    }
    ++next;
  }
  if (spec.fixed_param) {
    auto t = MakeTarget(base, spec.support_fraction, spec.amplitude * size, next, rng, false);
    up.insert(up.end(), t.begin(), t.end());
    down.insert(down.end(), t.begin(), t.end());
    ++next;
  }
  const int rows = 3 * base.rows();
  m.up_.resize(rows, k_total);
  m.up_.setFromTriplets(up.begin(), up.end());
  m.down_.resize(rows, k_total);
  m.down_.setFromTriplets(down.begin(), down.end());
  if (spec.kind == TestModelSpec::Kind::kLinear) m.down_ = m.up_;
  m.params_.resize(static_cast<size_t>(k_total));
  m.neutral_.resize(k_total);
  for (int k = 0; k < k_total; ++k) {
    ParamInfo& p = m.params_[static_cast<size_t>(k)];
    p.name = "param_" + std::to_string(k);
    p.id = std::to_string(100 + k);
    p.label = p.name;
    // Raw ranges like LAD's (-1..1 with neutral 0, or 0..1 with neutral 0).
    if (k % 3 == 0) {
      p.min = 0.0;
      p.max = 1.0;
      p.neutral = 0.0;
    } else {
      p.min = -2.0;
      p.max = 2.0;
      p.neutral = 0.0;
    }
    m.neutral_[k] = p.NeutralAlpha();
  }
  if (spec.fixed_param) m.params_.back().fitted = false;
  if (spec.importance) {
    m.importance_.resize(base.rows());
    for (Eigen::Index i = 0; i < base.rows(); ++i) {
      // The face (front, +z) matters more.
      m.importance_[i] = 0.5 + 0.5 * std::max(0.0, base(i, 2) / 90.0);
      if (spec.zero_weight_back_target && base(i, 2) < 0.0) m.importance_[i] = 0.0;
    }
  }
  m.name_ = spec.kind == TestModelSpec::Kind::kBlackBox    ? "test_blackbox"
            : spec.kind == TestModelSpec::Kind::kPiecewise ? "test_piecewise"
                                                           : "test_linear";
  return model;
}

std::unique_ptr<HeadModel> MakeLargeLinearModel(uint32_t seed) {
  TestModelSpec spec;
  spec.rings = 318;
  spec.segments = 320;  // 318 * 321 = 102078 vertices
  spec.num_params = 200;
  spec.support_fraction = 0.02;
  spec.seed = seed;
  return MakeTestModel(spec);
}

}  // namespace headfit::testing
