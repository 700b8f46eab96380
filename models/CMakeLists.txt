# Parametric head models: the interface, LAD, morph-target folders, black box.
find_package(pugixml REQUIRED)

add_library(headfit_models
  command_model.cc
  lad_export.cc
  lad_model.cc
  lad_xml.cc
  landmarks_io.cc
  linear_morphs.cc
  llm_reader.cc
  model.cc
  model_loader.cc
  morph_model.cc
)
target_include_directories(headfit_models PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_models PUBLIC headfit_core PRIVATE pugixml::pugixml)

# Writes sample_data/model/ (deterministic; see tools/make_sample_model.cc).
add_executable(headfit_make_sample_model tools/make_sample_model.cc)
target_link_libraries(headfit_make_sample_model PRIVATE headfit_models)

# The non-linear black-box example generator used by sample_data/blackbox/.
add_executable(headfit_blackbox_example tools/blackbox_example.cc)
target_link_libraries(headfit_blackbox_example PRIVATE headfit_core)
# Beside `headfit`, where the black-box loader looks for bare program names.
set_target_properties(headfit_blackbox_example PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# Shaded front/side preview with the landmark overlay (a visual check).
add_executable(headfit_model_preview tools/model_preview.cc)
# headfit_image_codec is defined in render/ (resolved at generate time).
target_link_libraries(headfit_model_preview PRIVATE headfit_models headfit_image_codec opencv_core
                      opencv_imgproc)

headfit_add_test(NAME models_test
  SOURCES linear_morphs_test.cc morph_model_test.cc sample_model_test.cc lad_test.cc
          command_model_test.cc reader_seeds_test.cc
  LIBS headfit_models OpenMeshCore)
# The test runs the generators; make sure they are built first.
if(TARGET models_test)
  add_dependencies(models_test headfit_make_sample_model headfit_blackbox_example)
  target_compile_definitions(models_test PRIVATE
    HEADFIT_MAKE_SAMPLE_MODEL="$<TARGET_FILE:headfit_make_sample_model>"
    HEADFIT_BLACKBOX_EXAMPLE="$<TARGET_FILE:headfit_blackbox_example>")
endif()

# Picks the LAD landmark map once from the head's geometry
# (configs/lad_landmarks.json is its stored output).
add_executable(headfit_make_lad_landmarks tools/make_lad_landmarks.cc)
target_link_libraries(headfit_make_lad_landmarks PRIVATE headfit_models)
