# render: software rasteriser, synthetic photos and their ground truth (see README.md).

# Image files for every module (image_codec.h): libpng, libjpeg and libtiff
# directly; headfit::Image (image.h) and the cv::Mat functions in one place.
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
find_package(TIFF REQUIRED)
add_library(headfit_image_codec image.cc image_codec.cc)
target_include_directories(headfit_image_codec PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_image_codec
  PUBLIC headfit_core opencv_core
  PRIVATE PNG::PNG JPEG::JPEG TIFF::TIFF)

add_library(headfit_render
  appearance.cc
  camera.cc
  noise.cc
  overlay.cc
  rasterizer.cc
  renderer.cc
  rig.cc
  synth.cc
  texture.cc
  tga.cc
)
target_include_directories(headfit_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_render
  PUBLIC headfit_core headfit_models headfit_image_codec
  PRIVATE Threads::Threads)
# Bit-identical images across machines: never fuse a*b+c into an FMA (the
# default on some targets), which would change rounding.
target_compile_options(headfit_render PRIVATE -ffp-contract=off)

# An in-memory head-like model for tests of this and other modules.
add_library(headfit_render_testing STATIC test_head_model.cc)
target_link_libraries(headfit_render_testing PUBLIC headfit_models)

headfit_add_test(NAME render_test
  SOURCES rasterizer_test.cc renderer_test.cc synth_test.cc
    tga_test.cc texture_test.cc camera_test.cc image_codec_test.cc
  # dlib: a JPEG encoder independent of the codec; zlib: hand-built PNGs.
  LIBS headfit_render headfit_render_testing dlib::dlib ZLIB::ZLIB)

# The sample photos regenerate bit-identically, and COLMAP registers all
# their views (about two minutes of CPU).
headfit_add_test(NAME render_slow_test
  SOURCES colmap_test.cc
  LIBS headfit_render
  LABELS slow)
if(TARGET render_slow_test)
  # `headfit` is defined in pipeline/ (added later; resolved at generate time).
  add_dependencies(render_slow_test headfit)
  target_compile_definitions(render_slow_test PRIVATE HEADFIT_BINARY="$<TARGET_FILE:headfit>")
endif()
