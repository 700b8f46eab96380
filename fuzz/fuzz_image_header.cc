// Fuzzes the photo header and EXIF parsers that run before any decoding.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "pipeline/image_info.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    headfit::ParseImageHeader(bytes, "fuzz.img");
  } catch (const headfit::InputError&) {
  }
  const headfit::ExifInfo exif = headfit::ParseExif(bytes);
  headfit::FocalLengthInPixels(exif, 640, 480, 0.0);
  return 0;
}
