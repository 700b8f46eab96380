#include "core/mesh.h"

// GCC 12 reports a false -Wmaybe-uninitialized inside OpenMesh's property
// containers when they are instantiated at -O2; the warning is not ours.
// (clang, used for the fuzzers, has no such warning and would flag the name.)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

struct DoubleTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext;
}

bool ParseDouble(std::string_view token, double* value) {
  // std::from_chars for double is available in GCC 11+.
  const char* end = token.data() + token.size();
  auto result = std::from_chars(token.data(), end, *value);
  return result.ec == std::errc() && result.ptr == end;
}

// An OBJ face corner "v", "v/t", "v//n" or "v/t/n"; negative is relative.
bool ParseCorner(std::string_view token, int num_vertices, int* index) {
  const size_t slash = token.find('/');
  std::string_view head = token.substr(0, slash);
  long value = 0;
  auto result = std::from_chars(head.data(), head.data() + head.size(), value);
  if (result.ec != std::errc() || result.ptr != head.data() + head.size() || value == 0) {
    return false;
  }
  long zero_based = value > 0 ? value - 1 : num_vertices + value;
  if (zero_based < 0 || zero_based > 0x7fffffff) return false;
  *index = static_cast<int>(zero_based);
  return true;
}

}  // namespace

Mesh ParseObj(const std::string& text, const std::string& source) {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  std::vector<std::string_view> tokens;
  while (std::getline(lines, line)) {
    ++line_number;
    tokens.clear();
    size_t pos = 0;
    while (pos < line.size()) {
      while (pos < line.size() && std::isspace(static_cast<unsigned char>(line[pos]))) ++pos;
      if (pos >= line.size() || line[pos] == '#') break;
      size_t end = pos;
      while (end < line.size() && !std::isspace(static_cast<unsigned char>(line[end]))) ++end;
      tokens.emplace_back(line.data() + pos, end - pos);
      pos = end;
    }
    if (tokens.empty()) continue;
    const auto where = [&]() { return source + ":" + std::to_string(line_number) + ": "; };
    if (tokens[0] == "v") {
      if (tokens.size() < 4) throw InputError(where() + "vertex needs 3 coordinates");
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k) {
        if (!ParseDouble(tokens[k + 1], &v[k]) || !std::isfinite(v[k])) {
          throw InputError(where() + "bad vertex coordinate '" + std::string(tokens[k + 1]) + "'");
        }
      }
      vertices.push_back(v);
    } else if (tokens[0] == "f") {
      if (tokens.size() < 4) throw InputError(where() + "face needs at least 3 vertices");
      std::vector<int> corners;
      for (size_t k = 1; k < tokens.size(); ++k) {
        int index = 0;
        if (!ParseCorner(tokens[k], static_cast<int>(vertices.size()), &index)) {
          throw InputError(where() + "bad face index '" + std::string(tokens[k]) + "'");
        }
        corners.push_back(index);
      }
      for (size_t k = 1; k + 1 < corners.size(); ++k) {
        faces.emplace_back(corners[0], corners[k], corners[k + 1]);
      }
    }
    // vt, vn, o, g, s, usemtl, mtllib: not needed for geometry.
  }
  Mesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  for (size_t i = 0; i < vertices.size(); ++i) mesh.vertices.row(i) = vertices[i];
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t i = 0; i < faces.size(); ++i) mesh.faces.row(i) = faces[i];
  if (mesh.num_vertices() == 0) throw InputError(source + ": no vertices");
  ValidateMesh(mesh, source);
  return mesh;
}

void ValidateMesh(const Mesh& mesh, const std::string& source) {
  if (!mesh.vertices.allFinite()) {
    throw InputError(source + ": non-finite (NaN or inf) vertex coordinate");
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.faces(f, k);
      if (v < 0 || v >= mesh.num_vertices()) {
        throw InputError(source + ": face " + std::to_string(f) + " uses vertex " +
                         std::to_string(v) + " but there are " +
                         std::to_string(mesh.num_vertices()) + " vertices");
      }
    }
    if (mesh.faces(f, 0) == mesh.faces(f, 1) || mesh.faces(f, 1) == mesh.faces(f, 2) ||
        mesh.faces(f, 0) == mesh.faces(f, 2)) {
      throw InputError(source + ": face " + std::to_string(f) + " repeats a vertex");
    }
  }
}

Mesh ReadMesh(const std::filesystem::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") return ParseObj(ReadFileToString(path), path.string());
  if (ext != ".ply" && ext != ".off" && ext != ".stl") {
    throw InputError(path.string() + ": unknown mesh format (expected .obj, .ply, .off or .stl)");
  }
  if (!std::filesystem::exists(path)) throw InputError(path.string() + ": no such file");
  OmMesh om;
  OpenMesh::IO::Options options;
  if (!OpenMesh::IO::read_mesh(om, path.string(), options)) {
    throw InputError(path.string() + ": cannot read mesh (corrupt or unsupported)");
  }
  Mesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  for (auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    mesh.vertices.row(vh.idx()) << p[0], p[1], p[2];
  }
  mesh.faces.resize(static_cast<Eigen::Index>(om.n_faces()), 3);
  for (auto fh : om.faces()) {
    int k = 0;
    for (auto vh : om.fv_range(fh)) {
      if (k < 3) mesh.faces(fh.idx(), k) = vh.idx();
      ++k;
    }
  }
  ValidateMesh(mesh, path.string());
  return mesh;
}

namespace {

// The text meshes' numbers go through std::to_chars: printf's formatting
// was ~5 % of the fit stage's profile, which writes four meshes.

// The shortest text that reads back as exactly `value` (a double or an int).
template <typename Number>
void AppendShortest(Number value, std::string* out) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

// As printf's %.<digits>g.
void AppendGeneral(double value, int digits, std::string* out) {
  char buffer[40];
  const auto result =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::general, digits);
  out->append(buffer, result.ptr);
}

std::string FormatObj(const Mesh& mesh) {
  std::string out;
  out.reserve(static_cast<size_t>(mesh.num_vertices()) * 64 + mesh.num_faces() * 24);
  out += "# written by headfit\n";
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    out += 'v';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendShortest(mesh.vertices(i, k), &out);
    }
    out += '\n';
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendShortest(mesh.faces(f, k) + 1, &out);
    }
    out += '\n';
  }
  return out;
}

}  // namespace

void WriteMesh(const std::filesystem::path& path, const Mesh& mesh) {
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") {
    WriteFileAtomic(path, FormatObj(mesh));
    return;
  }
  if (ext == ".ply") {
    WritePlyWithAttributes(path, mesh, {});
    return;
  }
  if (ext != ".off" && ext != ".stl") {
    throw InputError(path.string() + ": unknown mesh format for writing");
  }
  OmMesh om;
  std::vector<OmMesh::VertexHandle> handles;
  handles.reserve(mesh.num_vertices());
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    handles.push_back(om.add_vertex(
        OmMesh::Point(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2))));
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    om.add_face(handles[mesh.faces(f, 0)], handles[mesh.faces(f, 1)], handles[mesh.faces(f, 2)]);
  }
  AtomicFile file(path);
  OpenMesh::IO::Options options;
  if (!OpenMesh::IO::write_mesh(om, file.temp_path().string(), options, 10)) {
    throw StageError(path.string() + ": cannot write mesh");
  }
  file.Commit();
}

void WritePlyWithAttributes(const std::filesystem::path& path, const Mesh& mesh,
                            const VertexAttributes& attributes) {
  const int n = mesh.num_vertices();
  for (const auto& [name, values] : attributes.scalars) {
    if (values.size() != n) {
      throw StageError("PLY attribute '" + name + "' has " + std::to_string(values.size()) +
                       " values for " + std::to_string(n) + " vertices");
    }
  }
  const bool has_colors = attributes.colors.rows() == n && n > 0;
  std::string out = "ply\nformat ascii 1.0\ncomment written by headfit\n";
  out += "element vertex " + std::to_string(n) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  for (const auto& [name, values] : attributes.scalars) {
    out += "property double " + name + "\n";
  }
  if (has_colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "element face " + std::to_string(mesh.num_faces()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + static_cast<size_t>(n) * (36 + 12 * attributes.scalars.size()) +
              static_cast<size_t>(mesh.num_faces()) * 24);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (k > 0) out += ' ';
      AppendGeneral(mesh.vertices(i, k), 10, &out);
    }
    for (const auto& [name, values] : attributes.scalars) {
      out += ' ';
      AppendGeneral(values[i], 10, &out);
    }
    if (has_colors) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendShortest(attributes.colors(i, k), &out);
      }
    }
    out += '\n';
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    out += '3';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendShortest(mesh.faces(f, k), &out);
    }
    out += '\n';
  }
  WriteFileAtomic(path, out);
}

double MeanEdgeLength(const Mesh& mesh) {
  if (mesh.num_faces() == 0) return 0.0;
  double total = 0.0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      total += (mesh.vertices.row(mesh.faces(f, k)) - mesh.vertices.row(mesh.faces(f, (k + 1) % 3)))
                   .norm();
    }
  }
  return total / (3.0 * mesh.num_faces());
}

Eigen::Vector3d BoundingBoxSize(const Vertices& vertices) {
  if (vertices.rows() == 0) return Eigen::Vector3d::Zero();
  return (vertices.colwise().maxCoeff() - vertices.colwise().minCoeff()).transpose();
}

Vertices VertexNormals(const Vertices& vertices, const Faces& faces) {
  Vertices normals = Vertices::Zero(vertices.rows(), 3);
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = vertices.row(faces(f, 0));
    const Eigen::Vector3d b = vertices.row(faces(f, 1));
    const Eigen::Vector3d c = vertices.row(faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2 * area
    for (int k = 0; k < 3; ++k) normals.row(faces(f, k)) += n.transpose();
  }
  for (int i = 0; i < normals.rows(); ++i) {
    const double len = normals.row(i).norm();
    if (len > 0) normals.row(i) /= len;
  }
  return normals;
}

Eigen::Matrix<unsigned char, 1, 3> HeatmapColor(double value, double lo, double hi) {
  double t = hi > lo ? (value - lo) / (hi - lo) : 0.0;
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  // Piecewise-linear "jet": blue -> cyan -> green -> yellow -> red.
  const double r = std::clamp(std::min(4 * t - 1.5, -4 * t + 4.5), 0.0, 1.0);
  const double g = std::clamp(std::min(4 * t - 0.5, -4 * t + 3.5), 0.0, 1.0);
  const double b = std::clamp(std::min(4 * t + 0.5, -4 * t + 2.5), 0.0, 1.0);
  return {static_cast<unsigned char>(std::lround(255 * r)),
          static_cast<unsigned char>(std::lround(255 * g)),
          static_cast<unsigned char>(std::lround(255 * b))};
}

}  // namespace headfit
