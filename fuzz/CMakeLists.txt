# libFuzzer targets (configure with clang and -DHEADFIT_FUZZ=ON; see fuzz/README.md).
if(NOT HEADFIT_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HEADFIT_FUZZ needs clang (CXX=clang++)")
endif()

function(headfit_add_fuzzer name source)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARGN})
endfunction()

headfit_add_fuzzer(fuzz_obj fuzz_obj.cc headfit_core)
headfit_add_fuzzer(fuzz_config fuzz_config.cc headfit_core)
# The header parsers alone, so the fuzzer does not pull in the whole pipeline.
add_library(headfit_fuzz_image_info STATIC ${PROJECT_SOURCE_DIR}/pipeline/image_info.cc)
target_link_libraries(headfit_fuzz_image_info PUBLIC headfit_core PkgConfig::LIBEXIF TIFF::TIFF)
headfit_add_fuzzer(fuzz_image_header fuzz_image_header.cc headfit_fuzz_image_info)

# The model readers, each built from only the sources it needs.
find_package(pugixml REQUIRED)
add_library(headfit_fuzz_llm STATIC ${PROJECT_SOURCE_DIR}/models/llm_reader.cc)
target_link_libraries(headfit_fuzz_llm PUBLIC headfit_core)
headfit_add_fuzzer(fuzz_llm fuzz_llm.cc headfit_fuzz_llm)
add_library(headfit_fuzz_lad_xml STATIC ${PROJECT_SOURCE_DIR}/models/lad_xml.cc)
target_link_libraries(headfit_fuzz_lad_xml PUBLIC headfit_core PRIVATE pugixml::pugixml)
headfit_add_fuzzer(fuzz_lad_xml fuzz_lad_xml.cc headfit_fuzz_lad_xml)
add_library(headfit_fuzz_morph STATIC
  ${PROJECT_SOURCE_DIR}/models/landmarks_io.cc
  ${PROJECT_SOURCE_DIR}/models/linear_morphs.cc
  ${PROJECT_SOURCE_DIR}/models/model.cc
  ${PROJECT_SOURCE_DIR}/models/morph_model.cc)
target_link_libraries(headfit_fuzz_morph PUBLIC headfit_core)
headfit_add_fuzzer(fuzz_target fuzz_target.cc headfit_fuzz_morph)
headfit_add_fuzzer(fuzz_model_json fuzz_model_json.cc headfit_fuzz_morph)
# The photo decoders (render/image_codec.cc: libpng, libjpeg, libtiff).
headfit_add_fuzzer(fuzz_image_decode fuzz_image_decode.cc headfit_image_codec)
# The TGA reader of the LAD textures (render/), alone.
add_library(headfit_fuzz_tga STATIC ${PROJECT_SOURCE_DIR}/render/tga.cc)
target_link_libraries(headfit_fuzz_tga PUBLIC headfit_core)
headfit_add_fuzzer(fuzz_tga fuzz_tga.cc headfit_fuzz_tga)
