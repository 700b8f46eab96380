// Fuzzes the photo decoders (render/image_codec.h: PNG, JPEG, PPM/PGM, TIFF
// through libpng, libjpeg and libtiff): any input either decodes into an
// 8-bit image of the requested layout or throws InputError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "core/error.h"
#include "render/image_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  // The ingest refuses large photos before decoding; a small limit here
  // keeps a forged header from allocating past -malloc_limit_mb.
  constexpr long long kMaxPixels = 4 << 20;
  for (const headfit::PixelFormat format :
       {headfit::PixelFormat::kBgr, headfit::PixelFormat::kGray}) {
    try {
      const headfit::DecodedImage decoded =
          headfit::DecodeImage(bytes, "fuzz.img", format, kMaxPixels);
      const int type = format == headfit::PixelFormat::kBgr ? CV_8UC3 : CV_8UC1;
      if (decoded.pixels.empty() || decoded.pixels.type() != type ||
          decoded.pixels.total() > static_cast<size_t>(kMaxPixels)) {
        std::abort();
      }
    } catch (const headfit::InputError&) {
    }
  }
  return 0;
}
