// Fuzzes the TGA reader (LAD's texture layers): any input either decodes into
// an image whose pixel buffer matches its header, or throws InputError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "render/tga.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const headfit::TgaImage image = headfit::ParseTga(bytes, "fuzz.tga");
    const size_t expected = static_cast<size_t>(image.width) * image.height * image.channels;
    if (image.width <= 0 || image.height <= 0 || image.pixels.size() != expected) std::abort();
  } catch (const headfit::InputError&) {
  }
  return 0;
}
