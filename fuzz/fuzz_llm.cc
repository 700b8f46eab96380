// Fuzzes the .llm reader (LAD's binary mesh): any input either parses into a
// mesh whose indices are all in range or throws InputError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "models/llm_reader.h"

namespace {

// The reader's promise to its callers (lad_model.cc indexes with these).
void CheckInvariants(const headfit::LlmMesh& mesh) {
  const Eigen::Index n = mesh.positions.rows();
  if (mesh.normals.rows() != n || mesh.uvs.rows() != n) std::abort();
  if (n == 0 || mesh.weights.size() != (mesh.has_weights ? n : 0)) std::abort();
  if (!mesh.positions.allFinite() || !mesh.normals.allFinite()) std::abort();
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (mesh.faces(f, c) < 0 || mesh.faces(f, c) >= n) std::abort();
    }
  }
  for (const headfit::LlmMorph& morph : mesh.morphs) {
    if (morph.indices.size() != morph.delta_position.size()) std::abort();
    for (const int index : morph.indices) {
      if (index < 0 || index >= n) std::abort();
    }
  }
  for (const auto& [src, dst] : mesh.remaps) {
    if (src < 0 || src >= n || dst < 0 || dst >= n) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    CheckInvariants(headfit::ParseLlm(bytes, "fuzz.llm"));
  } catch (const headfit::InputError&) {
  }
  return 0;
}
