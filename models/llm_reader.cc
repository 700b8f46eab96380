#include "models/llm_reader.h"

#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

constexpr char kMagic[] = "Linden Binary Mesh 1.0";
constexpr int kNameBytes = 64;
// The viewer rejects morph vertex indices above this (spec 2.1).
constexpr uint32_t kMaxMorphIndex = 10000;

// A bounds-checked little-endian cursor; fields are unaligned, so memcpy.
class Cursor {
 public:
  Cursor(const std::string& bytes, const std::string& source) : bytes_(bytes), source_(source) {}

  size_t offset() const { return offset_; }
  bool AtEnd() const { return offset_ >= bytes_.size(); }
  size_t Remaining() const { return bytes_.size() - offset_; }

  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(source_ + ": at byte offset " + std::to_string(offset_) + ": " + what);
  }

  void Need(size_t n, const char* what) const {
    if (Remaining() < n) {
      Fail(std::string("file ends inside ") + what + " (needs " + std::to_string(n) + " bytes, " +
           std::to_string(Remaining()) + " left)");
    }
  }

  template <typename T>
  T Read(const char* what) {
    static_assert(std::is_trivially_copyable_v<T>);
    Need(sizeof(T), what);
    T value;
    std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return value;  // x86-64 and ARM64 Linux are little-endian like the file
  }

  double ReadFloat(const char* what) {
    const size_t at = offset_;
    const float value = Read<float>(what);
    if (!std::isfinite(value)) {
      throw InputError(source_ + ": at byte offset " + std::to_string(at) + ": " + what +
                       " is not finite");
    }
    return value;
  }

  Eigen::Vector3d ReadVec3(const char* what) {
    Eigen::Vector3d v;
    for (int c = 0; c < 3; ++c) v[c] = ReadFloat(what);
    return v;
  }

  std::string ReadName(const char* what) {
    Need(kNameBytes, what);
    const char* start = bytes_.data() + offset_;
    const size_t length = strnlen(start, kNameBytes);
    offset_ += kNameBytes;
    return std::string(start, length);
  }

  void Skip(size_t n, const char* what) {
    Need(n, what);
    offset_ += n;
  }

 private:
  const std::string& bytes_;
  const std::string& source_;
  size_t offset_ = 0;
};

}  // namespace

LlmMesh ParseLlm(const std::string& bytes, const std::string& source) {
  Cursor in(bytes, source);
  LlmMesh mesh;
  in.Need(24, "the magic header");
  if (bytes.compare(0, sizeof(kMagic) - 1, kMagic) != 0) {
    in.Fail("not a \"Linden Binary Mesh 1.0\" file (bad magic)");
  }
  in.Skip(24, "the magic header");
  mesh.has_weights = in.Read<uint8_t>("hasWeights") != 0;
  const bool has_detail = in.Read<uint8_t>("hasDetailTexCoords") != 0;
  mesh.header_position = in.ReadVec3("header position");
  mesh.header_rotation_deg = in.ReadVec3("header rotation");
  in.Read<uint8_t>("rotation order");
  mesh.header_scale = in.ReadVec3("header scale");
  const int n = in.Read<uint16_t>("numVertices");
  if (n == 0) in.Fail("numVertices is 0 (a full mesh needs vertices; LOD files are not read)");
  // Each array is allocated only once the file is known to hold it.
  in.Need(static_cast<size_t>(12) * n, "vertex coords");
  mesh.positions.resize(n, 3);
  for (int i = 0; i < n; ++i) mesh.positions.row(i) = in.ReadVec3("vertex coords").transpose();
  in.Need(static_cast<size_t>(12) * n, "vertex normals");
  mesh.normals.resize(n, 3);
  for (int i = 0; i < n; ++i) mesh.normals.row(i) = in.ReadVec3("vertex normals").transpose();
  in.Skip(static_cast<size_t>(12) * n, "binormals");
  in.Need(static_cast<size_t>(8) * n, "texCoords");
  mesh.uvs.resize(n, 2);
  for (int i = 0; i < n; ++i) {
    mesh.uvs(i, 0) = in.ReadFloat("texCoords");
    mesh.uvs(i, 1) = in.ReadFloat("texCoords");
  }
  // The viewer ignores the flag; skipping the block is the format's intent.
  if (has_detail) in.Skip(static_cast<size_t>(8) * n, "detailTexCoords");
  if (mesh.has_weights) {
    in.Need(static_cast<size_t>(4) * n, "skin weights");
    mesh.weights.resize(n);
    for (int i = 0; i < n; ++i) mesh.weights[i] = in.ReadFloat("skin weights");
  }
  const int num_faces = in.Read<uint16_t>("numFaces");
  in.Need(static_cast<size_t>(6) * num_faces, "the face indices");
  mesh.faces.resize(num_faces, 3);
  for (int f = 0; f < num_faces; ++f) {
    for (int c = 0; c < 3; ++c) {
      const int16_t index = in.Read<int16_t>("face indices");
      if (index < 0 || index >= n) {
        in.Fail("face " + std::to_string(f) + " has vertex index " + std::to_string(index) +
                " outside [0, " + std::to_string(n) + ")");
      }
      mesh.faces(f, c) = index;
    }
  }
  if (mesh.has_weights) {
    const int joints = in.Read<uint16_t>("numSkinJoints");
    in.Need(static_cast<size_t>(kNameBytes) * joints, "the joint names");
    for (int j = 0; j < joints; ++j) mesh.joint_names.push_back(in.ReadName("joint name"));
  }
  // Morphs until "End Morphs"; end of file also ends the loop (spec 2.1).
  while (!in.AtEnd()) {
    const std::string name = in.ReadName("morph name");
    if (name == "End Morphs") break;
    const size_t count_at = in.offset();
    const int32_t count = in.Read<int32_t>("morph vertex count");
    if (count < 0 || count > n) {
      throw InputError(source + ": at byte offset " + std::to_string(count_at) + ": morph \"" +
                       name + "\" has an invalid vertex count " + std::to_string(count));
    }
    in.Need(static_cast<size_t>(48) * count, "a morph's vertex records");
    LlmMorph morph;
    morph.name = name;
    morph.indices.reserve(count);
    morph.delta_position.reserve(count);
    for (int r = 0; r < count; ++r) {
      const size_t at = in.offset();
      const uint32_t index = in.Read<uint32_t>("morph vertex index");
      if (index > kMaxMorphIndex || static_cast<int>(index) >= n) {
        throw InputError(source + ": at byte offset " + std::to_string(at) + ": morph \"" + name +
                         "\" names vertex " + std::to_string(index) + " (mesh has " +
                         std::to_string(n) + ")");
      }
      morph.indices.push_back(static_cast<int>(index));
      morph.delta_position.push_back(in.ReadVec3("morph delta position"));
      in.Skip(12 + 12 + 8, "morph normal/binormal/uv deltas");
    }
    mesh.morphs.push_back(std::move(morph));
  }
  if (in.Remaining() >= 4) {
    const size_t count_at = in.offset();
    const int32_t remaps = in.Read<int32_t>("numRemaps");
    if (remaps < 0 || remaps > n) {
      throw InputError(source + ": at byte offset " + std::to_string(count_at) +
                       ": invalid remap count " + std::to_string(remaps));
    }
    in.Need(static_cast<size_t>(8) * remaps, "the remap table");
    for (int r = 0; r < remaps; ++r) {
      const size_t at = in.offset();
      const int32_t src = in.Read<int32_t>("remap source");
      const int32_t dst = in.Read<int32_t>("remap target");
      if (src < 0 || src >= n || dst < 0 || dst >= n) {
        throw InputError(source + ": at byte offset " + std::to_string(at) + ": remap (" +
                         std::to_string(src) + ", " + std::to_string(dst) + ") is out of range");
      }
      mesh.remaps.push_back({src, dst});
    }
  }
  return mesh;
}

LlmMesh ReadLlm(const std::filesystem::path& path) {
  return ParseLlm(ReadFileToString(path), path.string());
}

}  // namespace headfit
