// Fuzzes the .target reader (`vertex_index dx dy dz` lines): any input either
// parses or throws InputError, and what parses survives a write/read round
// trip unchanged.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "models/morph_model.h"

namespace {
// The sample model's vertex count; indices above it must be rejected.
constexpr int kNumVertices = 6762;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  headfit::SparseDelta delta;
  try {
    delta = headfit::ParseTarget(text, "fuzz.target", kNumVertices);
  } catch (const headfit::InputError&) {
    return 0;
  }
  if (delta.indices.size() != delta.offsets.size()) std::abort();
  // 17 significant digits print every double exactly.
  const std::string written = headfit::FormatTarget(delta, "round trip\nline 2", 17);
  const headfit::SparseDelta back = headfit::ParseTarget(written, "back.target", kNumVertices);
  if (back.indices != delta.indices || back.offsets != delta.offsets) std::abort();
  return 0;
}
