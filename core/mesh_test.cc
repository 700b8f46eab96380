#include "core/mesh.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

Mesh Tetrahedron() {
  Mesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1.0 / 3.0;
  mesh.faces.resize(4, 3);
  mesh.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return mesh;
}

TEST(MeshTest, ObjRoundTripIsExact) {
  const auto dir = testing::MakeTempDir("mesh");
  const Mesh mesh = Tetrahedron();
  WriteMesh(dir / "t.obj", mesh);
  const Mesh back = ReadMesh(dir / "t.obj");
  EXPECT_EQ(back.vertices, mesh.vertices);  // bit-exact: the shortest round-trip text
  EXPECT_EQ(back.faces, mesh.faces);
}

TEST(MeshTest, OtherFormatsKeepVertexOrder) {
  const auto dir = testing::MakeTempDir("mesh-formats");
  const Mesh mesh = Tetrahedron();
  for (const char* name : {"t.ply", "t.off", "t.stl"}) {
    WriteMesh(dir / name, mesh);
    const Mesh back = ReadMesh(dir / name);
    ASSERT_EQ(back.num_faces(), 4) << name;
    if (std::string(name) != "t.stl") {  // STL stores triangles, not vertices
      EXPECT_TRUE(back.vertices.isApprox(mesh.vertices, 1e-6)) << name;
      EXPECT_EQ(back.faces, mesh.faces) << name;
    }
  }
}

TEST(MeshTest, ObjParsesPolygonsNegativeIndicesAndSlashes) {
  const Mesh mesh = ParseObj(
      "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 -1/1\n", "quad.obj");
  ASSERT_EQ(mesh.num_faces(), 2);
  EXPECT_EQ(mesh.faces.row(1), Eigen::RowVector3i(0, 2, 3));
}

TEST(MeshTest, BadObjNamesFileAndLine) {
  const auto expect_error = [](const std::string& text, const std::string& needle) {
    try {
      ParseObj(text, "bad.obj");
      FAIL() << "no error for: " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("v 0 0 0\nv 1 0\n", "bad.obj:2");
  expect_error("v 0 0 nan\n", "bad.obj:1");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "uses vertex 8");
  expect_error("v 0 0 0\nf 1 x 2\n", "bad.obj:2");
  expect_error("", "no vertices");
}

TEST(MeshTest, NormalsOfATetrahedronPointOutward) {
  const Mesh mesh = Tetrahedron();
  const Vertices normals = VertexNormals(mesh.vertices, mesh.faces);
  const Eigen::RowVector3d centroid = mesh.vertices.colwise().mean();
  for (int i = 0; i < 4; ++i) {
    EXPECT_GT(normals.row(i).dot(mesh.vertices.row(i) - centroid), 0.0);
    EXPECT_NEAR(normals.row(i).norm(), 1.0, 1e-12);
  }
}

TEST(MeshTest, HeatmapEndsAreBlueAndRed) {
  EXPECT_EQ(HeatmapColor(0, 0, 1), (Eigen::Matrix<unsigned char, 1, 3>(0, 0, 128)));
  EXPECT_EQ(HeatmapColor(1, 0, 1), (Eigen::Matrix<unsigned char, 1, 3>(128, 0, 0)));
  EXPECT_EQ(HeatmapColor(std::nan(""), 0, 1), HeatmapColor(0, 0, 1));
}

}  // namespace
}  // namespace headfit
