// Fuzzes the OBJ reader: any input either parses into a valid mesh or throws
// InputError; nothing else (no crash, no other exception, no sanitizer report).
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const headfit::Mesh mesh = headfit::ParseObj(text, "fuzz.obj");
    headfit::ValidateMesh(mesh, "fuzz.obj");  // must hold for every parsed mesh
  } catch (const headfit::InputError&) {
  }
  return 0;
}
