// The shipped sample model: loads, is a closed manifold head of the right
// size with a usable landmark map, and regenerates byte-identically.
#if defined(__GNUC__) && !defined(__clang__)            // clang lacks the warning
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // OpenMesh at -O2
#endif

#include <gtest/gtest.h>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <cstdlib>
#include <random>

#include "core/file_util.h"
#include "core/testing.h"
#include "models/landmarks_io.h"
#include "models/model.h"

namespace headfit {
namespace {

const std::filesystem::path kSample = testing::SourceDir() / "sample_data" / "model";

TEST(SampleModelTest, IsAClosedManifoldHeadOfTheRightSize) {
  const auto model = LoadModel(kSample);
  EXPECT_EQ(model->Kind(), "morph");
  EXPECT_GE(model->NumVertices(), 5000);
  EXPECT_LE(model->NumVertices(), 20000);
  EXPECT_GE(model->NumParams(), 30);
  const Mesh mesh = model->EvaluateMesh(model->NeutralAlpha());

  OpenMesh::TriMesh_ArrayKernelT<> om;
  std::vector<OpenMesh::VertexHandle> handles;
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    handles.push_back(om.add_vertex(OpenMesh::Vec3f(0, 0, 0)));
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const auto fh = om.add_face(handles[mesh.faces(f, 0)], handles[mesh.faces(f, 1)],
                                handles[mesh.faces(f, 2)]);
    ASSERT_TRUE(fh.is_valid()) << "face " << f << " is non-manifold (OpenMesh refused it)";
  }
  int boundary_edges = 0;
  for (const auto eh : om.edges()) boundary_edges += om.is_boundary(eh) ? 1 : 0;
  EXPECT_EQ(boundary_edges, 0);
  for (const auto vh : om.vertices()) {
    EXPECT_TRUE(om.is_manifold(vh));
    EXPECT_FALSE(om.is_isolated(vh));
  }
  EXPECT_EQ(mesh.num_vertices() - static_cast<int>(om.n_edges()) + mesh.num_faces(), 2)
      << "Euler characteristic of a sphere";

  // Outward orientation: the signed volume is positive.
  double volume = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)).transpose();
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1)).transpose();
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2)).transpose();
    volume += a.dot(b.cross(c)) / 6.0;
  }
  EXPECT_GT(volume, 0.0);
  const Eigen::Vector3d size = BoundingBoxSize(mesh.vertices);
  EXPECT_NEAR(size.y(), 230.0, 15.0) << "head height in mm";
  EXPECT_EQ(model->Frame().units, "mm");
  EXPECT_NEAR(model->Frame().up.y(), 1.0, 0.0);
  EXPECT_NEAR(model->Frame().forward.z(), 1.0, 0.0);
}

TEST(SampleModelTest, LandmarksAreOnTheFaceAndMirrorSymmetric) {
  const auto model = LoadModel(kSample);
  const auto& map = model->Landmarks();
  ASSERT_EQ(map.bindings.size(), 68u);
  const Vertices v = model->Evaluate(model->NeutralAlpha());
  constexpr double kMirrorTolMm = 1e-3;
  for (const auto& b : map.bindings) {
    const Eigen::Vector3d p = map.Position(b, v, model->GetFaces());
    EXPECT_GT(p.z(), 0.0) << "landmark " << b.ibug_index << " is on the front";
    const auto& partner = map.bindings[static_cast<size_t>(IbugMirror(b.ibug_index) - 1)];
    const Eigen::Vector3d q = map.Position(partner, v, model->GetFaces());
    EXPECT_NEAR(p.x(), -q.x(), kMirrorTolMm) << b.ibug_index;
    EXPECT_NEAR(p.y(), q.y(), kMirrorTolMm) << b.ibug_index;
    EXPECT_NEAR(p.z(), q.z(), kMirrorTolMm) << b.ibug_index;
  }
  // The subject's right (iBUG 1, 37) is at -x; the nose tip is in front.
  EXPECT_LT(map.Position(map.bindings[0], v, model->GetFaces()).x(), -40.0);
  EXPECT_LT(map.Position(map.bindings[36], v, model->GetFaces()).x(), -30.0);
  const double nose_z = map.Position(map.bindings[30], v, model->GetFaces()).z();
  for (const auto& b : map.bindings) {
    EXPECT_LE(map.Position(b, v, model->GetFaces()).z(), nose_z + 1e-9);
  }
  // Face high, back of the head low.
  ASSERT_EQ(model->Importance().size(), model->NumVertices());
  EXPECT_GT(model->Importance()[map.bindings[30].vertex], 0.9);
  int back = 0;
  for (int i = 0; i < v.rows(); ++i) {
    if (v(i, 2) < -50) {
      EXPECT_LT(model->Importance()[i], 0.2);
      ++back;
    }
  }
  EXPECT_GT(back, 100);
}

TEST(SampleModelTest, ParamsAreLocalAndJacobianMatchesFiniteDifferences) {
  const auto model = LoadModel(kSample);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.05, 0.95);
  Eigen::VectorXd alpha(model->NumParams());
  for (int k = 0; k < alpha.size(); ++k) alpha[k] = u(rng);
  const Eigen::SparseMatrix<double> j = model->Jacobian(alpha);
  constexpr double kStep = 1e-4;
  constexpr double kTol = 1e-6;  // mm; exact up to rounding on a linear piece
  const Vertices at = model->Evaluate(alpha);
  int localised = 0;
  for (int k = 0; k < alpha.size(); ++k) {
    Eigen::VectorXd plus = alpha;
    plus[k] += kStep;
    const Vertices d = (model->Evaluate(plus) - at) / kStep;
    const Eigen::VectorXd column = Eigen::VectorXd(j.col(k));
    double err = 0;
    for (int i = 0; i < d.rows(); ++i) {
      for (int c = 0; c < 3; ++c) err = std::max(err, std::abs(d(i, c) - column[3 * i + c]));
    }
    EXPECT_LT(err, kTol) << model->Params()[k].name;
    EXPECT_GT(column.norm(), 0.0) << model->Params()[k].name << " moves nothing";
    if (j.col(k).nonZeros() < 3 * model->NumVertices() / 3) ++localised;
  }
  EXPECT_GE(localised, 28) << "most parameters move a local region only";
}

TEST(SampleModelTest, GeneratorIsDeterministic) {
  const auto dir = testing::MakeTempDir("sample_regen");
  const std::string command =
      std::string(HEADFIT_MAKE_SAMPLE_MODEL) + " " + dir.string() + " 2>/dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(kSample)) {
    if (!entry.is_regular_file()) continue;
    const auto relative = std::filesystem::relative(entry.path(), kSample);
    ASSERT_TRUE(std::filesystem::exists(dir / relative)) << relative;
    EXPECT_EQ(Sha256OfFile(entry.path()), Sha256OfFile(dir / relative))
        << relative << " differs from a fresh run of headfit_make_sample_model";
    ++files;
  }
  int fresh = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    fresh += entry.is_regular_file() ? 1 : 0;
  }
  EXPECT_EQ(files, fresh);
  EXPECT_GT(files, 30);
}

}  // namespace
}  // namespace headfit
