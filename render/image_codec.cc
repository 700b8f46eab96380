#include "render/image_codec.h"

// jpeglib.h uses size_t and FILE without including their headers.
// clang-format off
#include <cstddef>
#include <cstdio>
#include <jpeglib.h>
// clang-format on
#include <png.h>
#include <tiffio.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <csetjmp>
#include <cstdarg>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"

// libpng and libjpeg report fatal errors through a callback that must not
// return: it longjmps back to the setjmp in the Decode*Into functions below.
// Those functions keep only trivially destructible locals and write their
// results through pointers into their caller's objects, so the jump skips no
// destructor and leaves no half-updated local behind.

namespace headfit {
namespace {

// Damaged data can make a decoder warn for every block; the first few say it.
constexpr size_t kMaxWarnings = 20;

// Before allocating: a header can claim any size.
void CheckSize(uint64_t width, uint64_t height, const std::string& source, long long max_pixels) {
  if (width == 0 || height == 0) throw InputError(source + ": image has no pixels");
  if (width > (uint64_t{1} << 31) || height > (uint64_t{1} << 31) ||
      width * height > static_cast<uint64_t>(std::max(max_pixels, 1LL))) {
    throw InputError(source + ": image of " + std::to_string(width) + "x" + std::to_string(height) +
                     " pixels is too large to decode");
  }
}

[[noreturn]] void ThrowCannotDecode(const std::string& source, const std::string& reason) {
  throw InputError(source + ": cannot decode image (" + reason + ")");
}

// The fixed-point weights of cv::cvtColor(COLOR_BGR2GRAY) (ITU-R BT.601).
uint8_t GrayOf(int blue, int green, int red) {
  return static_cast<uint8_t>((blue * 1868 + green * 9617 + red * 4899 + (1 << 13)) >> 14);
}

cv::Mat BgrToGray(const cv::Mat& bgr) {
  cv::Mat gray(bgr.rows, bgr.cols, CV_8UC1);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    uint8_t* out = gray.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x, in += 3) out[x] = GrayOf(in[0], in[1], in[2]);
  }
  return gray;
}

// ------------------------------------------------------------------- PNG --

struct PngState {
  std::string_view bytes;
  size_t offset = 0;
  char error[256] = {0};
  std::vector<std::string>* warnings = nullptr;
  std::string* output = nullptr;  // encoding
};

[[noreturn]] void PngError(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngState*>(png_get_error_ptr(png));
  std::snprintf(state->error, sizeof(state->error), "libpng error: %s", message);
  png_longjmp(png, 1);
}

void PngWarning(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngState*>(png_get_error_ptr(png));
  if (state->warnings != nullptr && state->warnings->size() < kMaxWarnings) {
    state->warnings->push_back(std::string("libpng warning: ") + message);
  }
}

void PngRead(png_structp png, png_bytep data, size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  if (state->bytes.size() - state->offset < length) png_error(png, "unexpected end of data");
  std::memcpy(data, state->bytes.data() + state->offset, length);
  state->offset += length;
}

// The transformations of OpenCV's PNG decoder for IMREAD_COLOR /
// IMREAD_GRAYSCALE, so that photos decode to the same pixels as before.
bool DecodePngInto(png_structp png, png_infop info, PixelFormat format, const std::string& source,
                   long long max_pixels, cv::Mat* out, std::vector<png_bytep>* rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_info(png, info);
  const png_uint_32 width = png_get_image_width(png, info);
  const png_uint_32 height = png_get_image_height(png, info);
  const int bit_depth = png_get_bit_depth(png, info);
  const int color_type = png_get_color_type(png, info);
  CheckSize(width, height, source, max_pixels);  // InputError: an exception, not a jump
  if (bit_depth == 16) png_set_strip_16(png);    // the high byte
  png_set_strip_alpha(png);
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if ((color_type & PNG_COLOR_MASK_COLOR) == 0 && bit_depth < 8) {
    png_set_expand_gray_1_2_4_to_8(png);
  }
  const bool color = format == PixelFormat::kBgr;
  if ((color_type & PNG_COLOR_MASK_COLOR) != 0 && color) {
    png_set_bgr(png);
  } else if (color) {
    png_set_gray_to_rgb(png);
  } else {
    png_set_rgb_to_gray(png, 1, 0.299, 0.587);
  }
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const int channels = color ? 3 : 1;
  if (png_get_channels(png, info) != channels || png_get_bit_depth(png, info) != 8 ||
      png_get_rowbytes(png, info) != size_t{width} * channels) {
    png_error(png, "unexpected layout after conversion");
  }
  out->create(static_cast<int>(height), static_cast<int>(width), color ? CV_8UC3 : CV_8UC1);
  rows->resize(height);
  for (png_uint_32 y = 0; y < height; ++y) (*rows)[y] = out->ptr<uint8_t>(static_cast<int>(y));
  png_read_image(png, rows->data());
  png_read_end(png, nullptr);
  return true;
}

DecodedImage DecodePng(std::string_view bytes, const std::string& source, PixelFormat format,
                       long long max_pixels) {
  DecodedImage decoded;
  PngState state;
  state.bytes = bytes;
  state.warnings = &decoded.warnings;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &state, PngError, PngWarning);
  if (png == nullptr) ThrowCannotDecode(source, "libpng: out of memory");
  png_infop info = png_create_info_struct(png);
  struct Guard {
    png_structp* png;
    png_infop* info;
    ~Guard() { png_destroy_read_struct(png, info, nullptr); }
  } guard{&png, &info};
  if (info == nullptr) ThrowCannotDecode(source, "libpng: out of memory");
  png_set_read_fn(png, &state, PngRead);
  std::vector<png_bytep> rows;
  if (!DecodePngInto(png, info, format, source, max_pixels, &decoded.pixels, &rows)) {
    ThrowCannotDecode(source, state.error);
  }
  return decoded;
}

void PngWrite(png_structp png, png_bytep data, size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  try {
    state->output->append(reinterpret_cast<const char*>(data), length);
  } catch (const std::bad_alloc&) {
    png_error(png, "out of memory");
  }
}

void PngFlush(png_structp) {}

// The calls of OpenCV's PNG encoder, so that the same pixels still give the
// same bytes (the sample photos are compared byte for byte).
bool EncodePngInto(png_structp png, png_infop info, const cv::Mat& image,
                   PngCompression compression, std::vector<png_bytep>* rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  if (compression == PngCompression::kFast) {
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
    png_set_compression_level(png, Z_BEST_SPEED);
    png_set_compression_strategy(png, Z_RLE);
  } else {
    png_set_compression_level(png, Z_BEST_COMPRESSION);
    png_set_compression_strategy(png, Z_DEFAULT_STRATEGY);
  }
  const int channels = image.channels();
  png_set_IHDR(png, info, image.cols, image.rows, 8,
               channels == 1   ? PNG_COLOR_TYPE_GRAY
               : channels == 3 ? PNG_COLOR_TYPE_RGB
                               : PNG_COLOR_TYPE_RGB_ALPHA,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_set_bgr(png);
  png_write_image(png, rows->data());
  png_write_end(png, info);
  return true;
}

// ------------------------------------------------------------------ JPEG --

struct JpegErrors {
  jpeg_error_mgr manager;  // first: libjpeg passes &manager as cinfo->err
  std::jmp_buf jump;
  char error[JMSG_LENGTH_MAX] = {0};
  DecodedImage* decoded = nullptr;  // receives the warnings
};

[[noreturn]] void JpegErrorExit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  cinfo->err->format_message(cinfo, errors->error);
  std::longjmp(errors->jump, 1);
}

// Every warning is kept (libjpeg's own handler prints only the first, on
// stderr); trace messages (level >= 0) are dropped.
void JpegEmitMessage(j_common_ptr cinfo, int level) {
  if (level >= 0) return;
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  ++cinfo->err->num_warnings;
  char message[JMSG_LENGTH_MAX];
  cinfo->err->format_message(cinfo, message);
  DecodedImage* decoded = errors->decoded;
  if (decoded->damage.empty() && (std::strstr(message, "Corrupt JPEG data") != nullptr ||
                                  std::strstr(message, "Premature end of JPEG") != nullptr)) {
    decoded->damage = message;
  }
  if (decoded->warnings.size() < kMaxWarnings) decoded->warnings.push_back(message);
}

void JpegOutputMessage(j_common_ptr) {}

// Encoder warnings are not data damage; none is expected from pixels in memory.
void JpegIgnoreMessage(j_common_ptr, int) {}

// libjpeg's error manager for a (de)compressor: fatal errors longjmp to
// `errors->jump`, nothing is printed, warnings go to `emit_message`.
jpeg_error_mgr* JpegErrorManager(JpegErrors* errors, void (*emit_message)(j_common_ptr, int)) {
  jpeg_error_mgr* manager = jpeg_std_error(&errors->manager);
  manager->error_exit = JpegErrorExit;
  manager->emit_message = emit_message;
  manager->output_message = JpegOutputMessage;
  return manager;
}

// As OpenCV's JPEG decoder: libjpeg converts to BGR or grey itself; CMYK
// (4 components) is read as CMYK and converted after.
bool DecodeJpegInto(jpeg_decompress_struct* cinfo, JpegErrors* errors, std::string_view bytes,
                    PixelFormat format, const std::string& source, long long max_pixels,
                    cv::Mat* out, bool* cmyk) {
  if (setjmp(errors->jump)) return false;
  jpeg_create_decompress(cinfo);
  jpeg_mem_src(cinfo, reinterpret_cast<const unsigned char*>(bytes.data()),
               static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(cinfo, TRUE);
  CheckSize(cinfo->image_width, cinfo->image_height, source, max_pixels);
  *cmyk = cinfo->num_components == 4;
  if (*cmyk) {
    cinfo->out_color_space = JCS_CMYK;
  } else {
    cinfo->out_color_space = format == PixelFormat::kBgr ? JCS_EXT_BGR : JCS_GRAYSCALE;
  }
  jpeg_start_decompress(cinfo);
  const int channels = *cmyk ? 4 : format == PixelFormat::kBgr ? 3 : 1;
  if (cinfo->output_components != channels) {
    std::snprintf(errors->error, sizeof(errors->error), "unexpected %d output components",
                  cinfo->output_components);
    return false;
  }
  out->create(static_cast<int>(cinfo->output_height), static_cast<int>(cinfo->output_width),
              CV_8UC(channels));
  while (cinfo->output_scanline < cinfo->output_height) {
    JSAMPROW row = out->ptr<uint8_t>(static_cast<int>(cinfo->output_scanline));
    jpeg_read_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_decompress(cinfo);
  return true;
}

// libjpeg's CMYK from Adobe files is inverted (255 = no ink), so a channel's
// intensity is its value times K.
cv::Mat CmykToBgr(const cv::Mat& cmyk) {
  cv::Mat bgr(cmyk.rows, cmyk.cols, CV_8UC3);
  for (int y = 0; y < cmyk.rows; ++y) {
    const uint8_t* in = cmyk.ptr<uint8_t>(y);
    uint8_t* out = bgr.ptr<uint8_t>(y);
    for (int x = 0; x < cmyk.cols; ++x, in += 4, out += 3) {
      const int k = in[3];
      out[0] = static_cast<uint8_t>((in[2] * k + 127) / 255);
      out[1] = static_cast<uint8_t>((in[1] * k + 127) / 255);
      out[2] = static_cast<uint8_t>((in[0] * k + 127) / 255);
    }
  }
  return bgr;
}

DecodedImage DecodeJpeg(std::string_view bytes, const std::string& source, PixelFormat format,
                        long long max_pixels) {
  DecodedImage decoded;
  JpegErrors errors;
  errors.decoded = &decoded;
  jpeg_decompress_struct cinfo{};
  cinfo.err = JpegErrorManager(&errors, JpegEmitMessage);
  struct Guard {
    jpeg_decompress_struct* cinfo;
    ~Guard() { jpeg_destroy_decompress(cinfo); }
  } guard{&cinfo};
  bool cmyk = false;
  if (!DecodeJpegInto(&cinfo, &errors, bytes, format, source, max_pixels, &decoded.pixels, &cmyk)) {
    // Damaged data often ends in a fatal error ("Unsupported marker type")
    // after the warning that says what happened first.
    ThrowCannotDecode(source, decoded.damage.empty() ? std::string(errors.error)
                                                     : decoded.damage + "; " + errors.error);
  }
  if (cmyk) {
    decoded.pixels = CmykToBgr(decoded.pixels);
    if (format == PixelFormat::kGray) decoded.pixels = BgrToGray(decoded.pixels);
  }
  return decoded;
}

// Baseline JPEG with 4:4:4 chroma at `quality`.
// `*buffer` is allocated by libjpeg (jpeg_mem_dest); the caller frees it.
bool EncodeJpegInto(jpeg_compress_struct* cinfo, JpegErrors* errors, const cv::Mat& image,
                    int quality, unsigned char** buffer, unsigned long* size) {
  if (setjmp(errors->jump)) return false;
  jpeg_create_compress(cinfo);
  jpeg_mem_dest(cinfo, buffer, size);
  cinfo->image_width = static_cast<JDIMENSION>(image.cols);
  cinfo->image_height = static_cast<JDIMENSION>(image.rows);
  cinfo->input_components = image.channels();
  cinfo->in_color_space = image.channels() == 3 ? JCS_EXT_BGR : JCS_GRAYSCALE;
  jpeg_set_defaults(cinfo);
  jpeg_set_quality(cinfo, quality, TRUE);
  // Full-resolution chroma (4:4:4): the overlays are thin saturated lines on
  // photos, which libjpeg's default 4:2:0 smears into grey.
  for (int c = 0; c < cinfo->num_components; ++c) {
    cinfo->comp_info[c].h_samp_factor = 1;
    cinfo->comp_info[c].v_samp_factor = 1;
  }
  jpeg_start_compress(cinfo, TRUE);
  while (cinfo->next_scanline < cinfo->image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(image.ptr<uint8_t>(static_cast<int>(cinfo->next_scanline)));
    jpeg_write_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_compress(cinfo);
  return true;
}

// --------------------------------------------------------------- PPM/PGM --

// Netpbm P2/P5 (grey) and P3/P6 (RGB), maxval 1..65535 (16-bit binary
// samples are big-endian); samples are rescaled to 0..255.
DecodedImage DecodePnm(std::string_view bytes, const std::string& source, PixelFormat format,
                       long long max_pixels) {
  const char kind = bytes.size() >= 2 ? bytes[1] : '\0';
  const bool ascii = kind == '2' || kind == '3';
  const int channels = kind == '3' || kind == '6' ? 3 : 1;
  size_t at = 2;
  const auto skip_space_and_comments = [&] {
    while (at < bytes.size() &&
           (std::isspace(static_cast<unsigned char>(bytes[at])) || bytes[at] == '#')) {
      if (bytes[at] == '#') {
        while (at < bytes.size() && bytes[at] != '\n') ++at;
      } else {
        ++at;
      }
    }
  };
  const auto read_number = [&](const char* what) {
    skip_space_and_comments();
    uint64_t value = 0;
    size_t digits = 0;
    while (at < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[at]))) {
      if (++digits > 9) throw InputError(source + ": corrupt PPM (" + what + " too large)");
      value = value * 10 + static_cast<uint64_t>(bytes[at++] - '0');
    }
    if (digits == 0) throw InputError(source + ": corrupt PPM (no " + what + ")");
    return value;
  };
  const uint64_t width = read_number("width");
  const uint64_t height = read_number("height");
  const uint64_t maxval = read_number("maxval");
  if (maxval == 0 || maxval > 65535) throw InputError(source + ": corrupt PPM (bad maxval)");
  CheckSize(width, height, source, max_pixels);
  const uint64_t samples = width * height * channels;
  const auto scaled = [maxval](uint64_t v) {
    return static_cast<uint8_t>((std::min(v, maxval) * 255 + maxval / 2) / maxval);
  };
  const uint64_t sample_bytes = maxval > 255 ? 2 : 1;
  if (!ascii) ++at;  // the single whitespace character after maxval
  // An ASCII sample takes at least one character.
  if (at > bytes.size() || bytes.size() - at < samples * (ascii ? 1 : sample_bytes)) {
    throw InputError(source + ": truncated PPM");
  }
  cv::Mat rgb(static_cast<int>(height), static_cast<int>(width), CV_8UC(channels));
  uint8_t* out = rgb.ptr<uint8_t>();  // freshly allocated: continuous
  if (ascii) {
    for (uint64_t i = 0; i < samples; ++i) out[i] = scaled(read_number("sample"));
  } else {
    const auto* in = reinterpret_cast<const uint8_t*>(bytes.data() + at);
    for (uint64_t i = 0; i < samples; ++i) {
      if (sample_bytes == 1) {
        out[i] = maxval == 255 ? in[i] : scaled(in[i]);
      } else if (maxval == 65535) {
        out[i] = in[2 * i];  // the high byte, as for 16-bit PNGs
      } else {
        out[i] = scaled(uint64_t{in[2 * i]} << 8 | in[2 * i + 1]);
      }
    }
  }
  DecodedImage decoded;
  if (channels == 1) {
    if (format == PixelFormat::kGray) {
      decoded.pixels = rgb;
    } else {
      decoded.pixels.create(rgb.rows, rgb.cols, CV_8UC3);
      for (int y = 0; y < rgb.rows; ++y) {
        const uint8_t* g = rgb.ptr<uint8_t>(y);
        uint8_t* o = decoded.pixels.ptr<uint8_t>(y);
        for (int x = 0; x < rgb.cols; ++x) o[3 * x] = o[3 * x + 1] = o[3 * x + 2] = g[x];
      }
    }
    return decoded;
  }
  cv::Mat bgr(rgb.rows, rgb.cols, CV_8UC3);
  for (int y = 0; y < rgb.rows; ++y) {
    const uint8_t* in = rgb.ptr<uint8_t>(y);
    uint8_t* o = bgr.ptr<uint8_t>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      o[3 * x] = in[3 * x + 2];
      o[3 * x + 1] = in[3 * x + 1];
      o[3 * x + 2] = in[3 * x];
    }
  }
  decoded.pixels = format == PixelFormat::kGray ? BgrToGray(bgr) : bgr;
  return decoded;
}

// ------------------------------------------------------------------ TIFF --

struct TiffSource {
  std::string_view bytes;
  uint64_t offset = 0;
  char error[512] = {0};
};

tmsize_t TiffRead(thandle_t handle, void* data, tmsize_t size) {
  auto* source = static_cast<TiffSource*>(handle);
  const uint64_t n = std::min<uint64_t>(static_cast<uint64_t>(std::max<tmsize_t>(size, 0)),
                                        source->bytes.size() - source->offset);
  std::memcpy(data, source->bytes.data() + source->offset, n);
  source->offset += n;
  return static_cast<tmsize_t>(n);
}

tmsize_t TiffWrite(thandle_t, void*, tmsize_t) { return 0; }

toff_t TiffSeek(thandle_t handle, toff_t offset, int whence) {
  auto* source = static_cast<TiffSource*>(handle);
  uint64_t base = 0;
  if (whence == SEEK_CUR) base = source->offset;
  if (whence == SEEK_END) base = source->bytes.size();
  if (offset > source->bytes.size() || base > source->bytes.size() - offset) {
    return static_cast<toff_t>(-1);
  }
  source->offset = base + offset;
  return source->offset;
}

int TiffClose(thandle_t) { return 0; }
toff_t TiffSize(thandle_t handle) { return static_cast<TiffSource*>(handle)->bytes.size(); }
int TiffMap(thandle_t, void**, toff_t*) { return 0; }
void TiffUnmap(thandle_t, void*, toff_t) {}

int TiffErrorHandler(TIFF*, void* user_data, const char* module, const char* format, va_list args) {
  auto* source = static_cast<TiffSource*>(user_data);
  if (source->error[0] == '\0') {  // the first error says most
    const int n = std::snprintf(source->error, sizeof(source->error),
                                "libtiff: %s: ", module != nullptr ? module : "");
    if (n > 0 && static_cast<size_t>(n) < sizeof(source->error)) {
      std::vsnprintf(source->error + n, sizeof(source->error) - n, format, args);
    }
  }
  return 1;  // handled: the global handler (stderr) is not called
}

// Camera TIFFs carry tags libtiff does not know; that is not worth a warning.
int TiffWarningHandler(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// Through libtiff's RGBA interface, which handles every photometric
// interpretation, bit depth and compression; requesting the file's own
// orientation keeps the rows as stored.
DecodedImage DecodeTiff(std::string_view bytes, const std::string& source, PixelFormat format,
                        long long max_pixels) {
  TiffSource input;
  input.bytes = bytes;
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  if (options == nullptr) ThrowCannotDecode(source, "libtiff: out of memory");
  TIFFOpenOptionsSetErrorHandlerExtR(options, TiffErrorHandler, &input);
  TIFFOpenOptionsSetWarningHandlerExtR(options, TiffWarningHandler, nullptr);
  TIFF* tiff = TIFFClientOpenExt(source.c_str(), "rm", &input, TiffRead, TiffWrite, TiffSeek,
                                 TiffClose, TiffSize, TiffMap, TiffUnmap, options);
  TIFFOpenOptionsFree(options);
  if (tiff == nullptr) ThrowCannotDecode(source, input.error[0] ? input.error : "libtiff");
  struct Guard {
    TIFF* tiff;
    ~Guard() { TIFFClose(tiff); }
  } guard{tiff};
  uint32_t width = 0;
  uint32_t height = 0;
  uint16_t orientation = ORIENTATION_TOPLEFT;
  TIFFGetField(tiff, TIFFTAG_IMAGEWIDTH, &width);
  TIFFGetField(tiff, TIFFTAG_IMAGELENGTH, &height);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_ORIENTATION, &orientation);
  CheckSize(width, height, source, max_pixels);
  char why[1024] = {0};
  if (!TIFFRGBAImageOK(tiff, why)) ThrowCannotDecode(source, std::string("libtiff: ") + why);
  std::vector<uint32_t> abgr(size_t{width} * height);
  if (!TIFFReadRGBAImageOriented(tiff, width, height, abgr.data(),
                                 std::clamp<int>(orientation, 1, 8), /*stop_on_error=*/1)) {
    ThrowCannotDecode(source, input.error[0] ? input.error : "libtiff: cannot read the pixels");
  }
  cv::Mat bgr(static_cast<int>(height), static_cast<int>(width), CV_8UC3);
  for (uint32_t y = 0; y < height; ++y) {
    const uint32_t* in = &abgr[size_t{y} * width];
    uint8_t* out = bgr.ptr<uint8_t>(static_cast<int>(y));
    for (uint32_t x = 0; x < width; ++x) {
      out[3 * x] = static_cast<uint8_t>(TIFFGetB(in[x]));
      out[3 * x + 1] = static_cast<uint8_t>(TIFFGetG(in[x]));
      out[3 * x + 2] = static_cast<uint8_t>(TIFFGetR(in[x]));
    }
  }
  DecodedImage decoded;
  decoded.pixels = format == PixelFormat::kGray ? BgrToGray(bgr) : bgr;
  return decoded;
}

cv::Mat ReadImageFile(const std::filesystem::path& path, PixelFormat format) {
  DecodedImage decoded = DecodeImage(ReadFileToString(path), path.string(), format);
  if (!decoded.damage.empty()) {
    throw InputError(path.string() + ": corrupt image data (" + decoded.damage + ")");
  }
  for (const std::string& warning : decoded.warnings) {
    LogVerbose(path.string() + ": the image decoder says: " + warning);
  }
  return decoded.pixels;
}

}  // namespace

DecodedImage DecodeImage(std::string_view bytes, const std::string& source, PixelFormat format,
                         long long max_pixels) {
  const auto starts_with = [&](std::string_view prefix) {
    return bytes.substr(0, prefix.size()) == prefix;
  };
  if (bytes.empty()) throw InputError(source + ": empty file (0 bytes)");
  if (starts_with(std::string_view("\x89PNG\r\n\x1a\n", 8)))
    return DecodePng(bytes, source, format, max_pixels);
  if (starts_with("\xff\xd8")) return DecodeJpeg(bytes, source, format, max_pixels);
  if (bytes.size() >= 2 && bytes[0] == 'P' && std::strchr("2356", bytes[1]) != nullptr &&
      bytes[1] != '\0') {
    return DecodePnm(bytes, source, format, max_pixels);
  }
  if (starts_with(std::string_view("II*\0", 4)) || starts_with(std::string_view("MM\0*", 4))) {
    return DecodeTiff(bytes, source, format, max_pixels);
  }
  throw InputError(source + ": not a JPEG, PNG, TIFF or PPM image");
}

cv::Mat ReadBgrImage(const std::filesystem::path& path) {
  return ReadImageFile(path, PixelFormat::kBgr);
}

cv::Mat ReadGrayImage(const std::filesystem::path& path) {
  return ReadImageFile(path, PixelFormat::kGray);
}

std::string EncodePng(const cv::Mat& image, PngCompression compression) {
  const int channels = image.channels();
  if (image.depth() != CV_8U || (channels != 1 && channels != 3 && channels != 4) ||
      image.empty()) {
    throw StageError("EncodePng: expected a non-empty 8-bit image with 1, 3 or 4 channels");
  }
  std::string output;
  PngState state;
  state.output = &output;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &state, PngError, PngWarning);
  if (png == nullptr) throw StageError("EncodePng: out of memory");
  png_infop info = png_create_info_struct(png);
  struct Guard {
    png_structp* png;
    png_infop* info;
    ~Guard() { png_destroy_write_struct(png, info); }
  } guard{&png, &info};
  if (info == nullptr) throw StageError("EncodePng: out of memory");
  png_set_write_fn(png, &state, PngWrite, PngFlush);
  std::vector<png_bytep> rows(image.rows);
  for (int y = 0; y < image.rows; ++y) rows[y] = const_cast<png_bytep>(image.ptr<uint8_t>(y));
  if (!EncodePngInto(png, info, image, compression, &rows)) {
    throw StageError(std::string("EncodePng: ") + state.error);
  }
  return output;
}

cv::Mat UprightFromStored(const cv::Mat& stored, int orientation) {
  cv::Mat upright;
  switch (orientation) {
    case 1: return stored;
    case 2: cv::flip(stored, upright, 1); break;   // mirrored left-right
    case 3: cv::rotate(stored, upright, cv::ROTATE_180); break;
    case 4: cv::flip(stored, upright, 0); break;   // mirrored top-bottom
    case 5: cv::transpose(stored, upright); break;  // row 0 is the left column
    case 6: cv::rotate(stored, upright, cv::ROTATE_90_CLOCKWISE); break;
    case 7:  // transverse: the transpose turned by 180 degrees
      cv::transpose(stored, upright);
      cv::rotate(upright, upright, cv::ROTATE_180);
      break;
    case 8: cv::rotate(stored, upright, cv::ROTATE_90_COUNTERCLOCKWISE); break;
    default:
      throw InputError("EXIF orientation " + std::to_string(orientation) + " is not in 1..8");
  }
  return upright;
}

cv::Mat StoredFromUpright(const cv::Mat& upright, int orientation) {
  // Mirrors, 180 degrees and the two transposes are their own inverses.
  if (orientation == 6) return UprightFromStored(upright, 8);
  if (orientation == 8) return UprightFromStored(upright, 6);
  return UprightFromStored(upright, orientation);
}

std::string EncodeJpeg(const cv::Mat& image, int quality) {
  const int channels = image.channels();
  if (image.depth() != CV_8U || (channels != 1 && channels != 3) || image.empty()) {
    throw StageError("EncodeJpeg: expected a non-empty 8-bit image with 1 or 3 channels");
  }
  if (quality < 1 || quality > 100) {
    throw StageError("EncodeJpeg: quality " + std::to_string(quality) + " is not in 1..100");
  }
  JpegErrors errors;
  jpeg_compress_struct cinfo{};
  cinfo.err = JpegErrorManager(&errors, JpegIgnoreMessage);
  unsigned char* buffer = nullptr;
  unsigned long size = 0;
  struct Guard {
    jpeg_compress_struct* cinfo;
    unsigned char** buffer;
    ~Guard() {
      jpeg_destroy_compress(cinfo);
      std::free(*buffer);
    }
  } guard{&cinfo, &buffer};
  if (!EncodeJpegInto(&cinfo, &errors, image, quality, &buffer, &size)) {
    throw StageError(std::string("EncodeJpeg: ") + errors.error);
  }
  return std::string(reinterpret_cast<const char*>(buffer), size);
}

void WriteImageAtomic(const std::filesystem::path& path, const cv::Mat& image,
                      PngCompression compression) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  const bool jpeg = extension == ".jpg" || extension == ".jpeg";
  if (extension != ".png" && !jpeg) {
    throw StageError(path.string() + ": cannot write the image (only .png and .jpg are supported)");
  }
  std::string bytes;
  try {
    bytes = jpeg ? EncodeJpeg(image) : EncodePng(image, compression);
  } catch (const StageError& e) {
    throw StageError(path.string() + ": cannot write the image (" + e.what() + ")");
  }
  AtomicFile file(path);
  {
    std::ofstream out(file.temp_path(), std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw StageError(path.string() + ": cannot write the image");
  }
  file.Commit();
}

}  // namespace headfit
