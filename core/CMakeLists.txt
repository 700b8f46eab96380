add_library(headfit_core
  config.cc
  data_dir.cc
  file_format.cc
  options.cc
  file_util.cc
  interrupt.cc
  log.cc
  markup.cc
  mesh.cc
  mesh_query.cc
  parallel.cc
)
target_include_directories(headfit_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE OpenMeshCore yaml-cpp OpenSSL::Crypto)
target_link_libraries(headfit_core PRIVATE Threads::Threads)  # interrupt watcher
# Installed data relative to the executable, not an absolute prefix, so that
# a moved or copied install finds its own data (core/data_dir.h).
set_source_files_properties(data_dir.cc PROPERTIES COMPILE_DEFINITIONS
  HEADFIT_INSTALL_DATA_RELATIVE="${HEADFIT_INSTALL_DATA_RELATIVE}")

# Test support: locating ../shared and skipping (or failing under CI).
if(HEADFIT_BUILD_TESTS)
  add_library(headfit_testing STATIC testing.cc)
  target_link_libraries(headfit_testing PUBLIC headfit_core GTest::gtest)
endif()

headfit_add_test(NAME core_test
  SOURCES config_test.cc data_dir_test.cc file_format_test.cc file_util_test.cc mesh_test.cc
          mesh_query_test.cc interrupt_test.cc markup_test.cc parallel_test.cc
  LIBS headfit_core)
