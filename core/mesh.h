// The plain mesh value type used in every hot path, and its file formats.
//
// OBJ is read and written by our own code so that vertex order and count are
// preserved exactly (outputs compare by index with the model's base mesh) and
// errors name the file and line. PLY, OFF and STL go through OpenMesh.
#ifndef HEADFIT_CORE_MESH_H_
#define HEADFIT_CORE_MESH_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace headfit {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // #V x 3
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3>;        // #F x 3, CCW

struct Mesh {
  Vertices vertices;
  Faces faces;
  int num_vertices() const { return static_cast<int>(vertices.rows()); }
  int num_faces() const { return static_cast<int>(faces.rows()); }
};

// Per-vertex data written beside a mesh in PLY (scalars and an RGB colour).
struct VertexAttributes {
  std::vector<std::pair<std::string, Eigen::VectorXd>> scalars;
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> colors;  // empty or #V x 3
};

// Reads .obj/.ply/.off/.stl (by extension, any case). Polygons are fan
// triangulated. Throws InputError naming the file (and line for OBJ).
Mesh ReadMesh(const std::filesystem::path& path);

// Writes by extension, atomically. OBJ keeps full double precision.
void WriteMesh(const std::filesystem::path& path, const Mesh& mesh);

// ASCII PLY with extra per-vertex properties, atomically.
void WritePlyWithAttributes(const std::filesystem::path& path, const Mesh& mesh,
                            const VertexAttributes& attributes);

// Parses OBJ text (`source` names it in errors).
Mesh ParseObj(const std::string& text, const std::string& source);

// Throws InputError (naming `source`) if any vertex is non-finite or any face
// index is out of range or repeats a vertex.
void ValidateMesh(const Mesh& mesh, const std::string& source);

// Mean edge length and axis-aligned extent, used for scale-aware tolerances.
double MeanEdgeLength(const Mesh& mesh);
Eigen::Vector3d BoundingBoxSize(const Vertices& vertices);

// Per-vertex unit normals (area-weighted face normals).
Vertices VertexNormals(const Vertices& vertices, const Faces& faces);

// Maps a scalar in [lo, hi] to a blue-cyan-green-yellow-red heatmap colour.
Eigen::Matrix<unsigned char, 1, 3> HeatmapColor(double value, double lo, double hi);

}  // namespace headfit

#endif  // HEADFIT_CORE_MESH_H_
