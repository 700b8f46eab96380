#include "render/test_head_model.h"

#include <cmath>
#include <limits>
#include <vector>

namespace headfit {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Frontal (x = subject's left = image right, y = up) landmark layout in mm.
std::vector<Eigen::Vector2d> CanonicalLandmarks() {
  std::vector<Eigen::Vector2d> p;
  for (int i = 0; i < 17; ++i) {  // 1-17 jaw
    const double t = kPi * i / 16.0;
    p.emplace_back(-62.0 * std::cos(t), 20.0 - 88.0 * std::sin(t));
  }
  for (int i = 0; i < 5; ++i) {  // 18-22 right brow, 23-27 left brow
    p.emplace_back(-55.0 + 10.5 * i, 50.0 + 6.0 * std::sin(kPi * i / 4.0));
  }
  for (int i = 0; i < 5; ++i) p.emplace_back(13.0 + 10.5 * i, 50.0 + 6.0 * std::sin(kPi * i / 4.0));
  for (double y : {35.0, 23.0, 11.0, 0.0}) p.emplace_back(0.0, y);  // 28-31 nose
  for (int i = 0; i < 5; ++i) {                                     // 32-36 nostrils
    p.emplace_back(-14.0 + 7.0 * i, -9.0 - 2.0 * (i == 2 ? 1.0 : (i % 2 == 1 ? 0.5 : 0.0)));
  }
  const double eye[6][2] = {{-46, 35}, {-37, 39}, {-27, 39}, {-18, 35}, {-27, 31}, {-37, 31}};
  for (auto& e : eye) p.emplace_back(e[0], e[1]);  // 37-42
  const double eye2[6][2] = {{18, 35}, {27, 39}, {37, 39}, {46, 35}, {37, 31}, {27, 31}};
  for (auto& e : eye2) p.emplace_back(e[0], e[1]);  // 43-48
  const double lip[12][2] = {{-25, -30}, {-16, -24}, {-6, -21}, {0, -22}, {6, -21},  {16, -24},
                             {25, -30},  {16, -37},  {6, -40},  {0, -41}, {-6, -40}, {-16, -37}};
  for (auto& e : lip) p.emplace_back(e[0], e[1]);  // 49-60
  const double inner[8][2] = {{-21, -30}, {-8, -28}, {0, -28}, {8, -28},
                              {21, -30},  {8, -31},  {0, -31}, {-8, -31}};
  for (auto& e : inner) p.emplace_back(e[0], e[1]);  // 61-68
  return p;
}

class TestHeadModel : public HeadModel {
 public:
  explicit TestHeadModel(int rings) {
    params_ = {{"width", "width", "width", 0.85, 1.15, 1.0, true},
               {"nose", "nose", "nose length", 0.0, 24.0, 12.0, true}};
    // UV sphere: poles on the y axis.
    const int segments = 2 * rings;
    unit_.resize((rings - 1) * segments + 2, 3);
    int v = 0;
    unit_.row(v++) << 0, 1, 0;
    for (int r = 1; r < rings; ++r) {
      const double theta = kPi * r / rings;
      for (int s = 0; s < segments; ++s) {
        const double phi = 2.0 * kPi * s / segments;
        unit_.row(v++) << std::sin(theta) * std::sin(phi), std::cos(theta),
            std::sin(theta) * std::cos(phi);
      }
    }
    unit_.row(v++) << 0, -1, 0;
    std::vector<Eigen::Vector3i> tris;
    auto id = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
    // CCW seen from outside (outward normals).
    for (int s = 0; s < segments; ++s) tris.emplace_back(0, id(1, s), id(1, s + 1));
    for (int r = 1; r < rings - 1; ++r) {
      for (int s = 0; s < segments; ++s) {
        tris.emplace_back(id(r, s), id(r + 1, s), id(r + 1, s + 1));
        tris.emplace_back(id(r, s), id(r + 1, s + 1), id(r, s + 1));
      }
    }
    const int south = static_cast<int>(unit_.rows()) - 1;
    for (int s = 0; s < segments; ++s)
      tris.emplace_back(south, id(rings - 1, s + 1), id(rings - 1, s));
    faces_.resize(static_cast<int>(tris.size()), 3);
    for (size_t i = 0; i < tris.size(); ++i) faces_.row(static_cast<int>(i)) = tris[i].transpose();
    BindLandmarks();
  }

  std::string Kind() const override { return "test"; }
  std::string Name() const override { return "test-head"; }
  std::filesystem::path Source() const override { return "memory:test-head"; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return static_cast<int>(unit_.rows()); }
  const Faces& GetFaces() const override { return faces_; }
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    return Shape(params_[0].ToRaw(alpha[0]), params_[1].ToRaw(alpha[1]));
  }

 private:
  // Ellipsoid 75 x 100 x 90 mm (semi-axes), x scaled by `width`, with a
  // Gaussian nose of height `nose` in front.
  Vertices Shape(double width, double nose) const {
    Vertices out(unit_.rows(), 3);
    for (int v = 0; v < unit_.rows(); ++v) {
      const Eigen::Vector3d u = unit_.row(v).transpose();
      Eigen::Vector3d p(75.0 * width * u.x(), 100.0 * u.y(), 90.0 * u.z());
      const double dx = p.x() / width, dy = p.y() - 12.0;
      if (u.z() > 0.0)
        p.z() += nose * std::exp(-(dx * dx) / (2 * 8.0 * 8.0) - dy * dy / (2 * 16.0 * 16.0));
      out.row(v) = p.transpose();
    }
    return out;
  }

  // Landmarks: a ray along -z from in front of the neutral head at the
  // canonical (x, y) hits a face; its barycentric coordinates bind it.
  void BindLandmarks() {
    const Vertices base = Shape(1.0, 12.0);
    const auto points = CanonicalLandmarks();
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d origin(points[i].x(), points[i].y(), 500.0);
      const Eigen::Vector3d dir(0, 0, -1);
      double best_t = std::numeric_limits<double>::infinity();
      LandmarkBinding binding;
      binding.ibug_index = static_cast<int>(i) + 1;
      for (int f = 0; f < faces_.rows(); ++f) {
        const Eigen::Vector3d a = base.row(faces_(f, 0)).transpose();
        const Eigen::Vector3d b = base.row(faces_(f, 1)).transpose();
        const Eigen::Vector3d c = base.row(faces_(f, 2)).transpose();
        // Moller-Trumbore.
        const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = dir.cross(e2);
        const double det = e1.dot(pv);
        if (std::abs(det) < 1e-12) continue;
        const Eigen::Vector3d tv = origin - a;
        const double u = tv.dot(pv) / det;
        const Eigen::Vector3d qv = tv.cross(e1);
        const double w = dir.dot(qv) / det;
        const double t = e2.dot(qv) / det;
        if (u < 0 || w < 0 || u + w > 1 || t <= 0 || t >= best_t) continue;
        best_t = t;
        binding.face = f;
        binding.barycentric = Eigen::Vector3d(1 - u - w, u, w);
      }
      if (binding.face >= 0) landmarks_.bindings.push_back(binding);
    }
  }

  std::vector<ParamInfo> params_;
  Vertices unit_;
  Faces faces_;
  LandmarkMap landmarks_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
};

}  // namespace

std::unique_ptr<HeadModel> MakeTestHeadModel(int rings) {
  return std::make_unique<TestHeadModel>(rings);
}

}  // namespace headfit

namespace headfit {

RenderPart MakeSpherePart(const Eigen::Vector3d& centre, double radius,
                          const Eigen::Vector3d& forward, const Eigen::Vector3d& up,
                          const std::string& kind, int rings) {
  const Eigen::Vector3d x = forward.normalized();
  const Eigen::Vector3d z = (up - up.dot(x) * x).normalized();
  const Eigen::Vector3d y = z.cross(x);
  const int segments = 2 * rings;
  RenderPart part;
  part.kind = kind;
  part.name = kind + "_test";
  // Poles on the local X axis so the cornea (+X) is a vertex.
  part.local.resize((rings - 1) * segments + 2, 3);
  part.local.row(0) = Eigen::RowVector3d(1, 0, 0);
  part.local.row(1) = Eigen::RowVector3d(-1, 0, 0);
  for (int r = 1; r < rings; ++r) {
    const double theta = kPi * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2.0 * kPi * s / segments;
      part.local.row(2 + (r - 1) * segments + s) = Eigen::RowVector3d(
          std::cos(theta), std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi));
    }
  }
  auto ring = [&](int r, int s) { return 2 + (r - 1) * segments + s % segments; };
  std::vector<Eigen::Vector3i> faces;
  for (int s = 0; s < segments; ++s) {
    faces.emplace_back(0, ring(1, s), ring(1, s + 1));
    faces.emplace_back(1, ring(rings - 1, s + 1), ring(rings - 1, s));
    for (int r = 1; r + 1 < rings; ++r) {
      faces.emplace_back(ring(r, s), ring(r + 1, s), ring(r + 1, s + 1));
      faces.emplace_back(ring(r, s), ring(r + 1, s + 1), ring(r, s + 1));
    }
  }
  part.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) part.faces.row(f) = faces[f].transpose();
  Eigen::Matrix3d axes;
  axes << x, y, z;  // columns: local axes in the world
  part.vertices = (radius * part.local * axes.transpose()).rowwise() + centre.transpose();
  return part;
}

}  // namespace headfit
