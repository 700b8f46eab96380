# End-to-end tests that drive the `headfit` executable.
headfit_add_test(NAME cli_test
  SOURCES cli_test.cc test_util.cc
  LIBS headfit_core headfit_image_codec opencv_core
  LABELS e2e)
target_compile_definitions(cli_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
add_dependencies(cli_test headfit)

# The bad-input catalogue of issue 9 (tests/robustness_test.cc).
headfit_add_test(NAME robustness_test
  SOURCES robustness_test.cc test_util.cc
  # dlib: an encoder independent of headfit's for the JPEG test photos.
  LIBS headfit_core headfit_image_codec opencv_core dlib::dlib
  LABELS e2e)
target_compile_definitions(robustness_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
add_dependencies(robustness_test headfit)

# A test program that drives the `headfit` executable, with its fast cases
# (gtest filter FAST, label e2e) in the default run and its SLOW ones
# labelled slow.
function(headfit_add_e2e_program NAME)
  cmake_parse_arguments(P "" "FAST;SLOW;FAST_TIMEOUT" "LIBS" ${ARGN})
  if(NOT HEADFIT_BUILD_TESTS)
    return()
  endif()
  add_executable(${NAME} ${NAME}.cc test_util.cc)
  target_link_libraries(${NAME} PRIVATE ${P_LIBS} headfit_core headfit_testing GTest::gtest
                        GTest::gtest_main)
  target_compile_definitions(${NAME} PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
  add_dependencies(${NAME} headfit)
  gtest_discover_tests(${NAME} TEST_FILTER "${P_FAST}" TEST_LIST ${NAME}_fast_tests
                       PROPERTIES LABELS e2e TIMEOUT ${P_FAST_TIMEOUT}
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(${NAME} TEST_FILTER "${P_SLOW}" TEST_LIST ${NAME}_slow_tests
                       PROPERTIES LABELS slow TIMEOUT 3600
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endfunction()

# Interrupt safety (tests/interrupt_test.cc): the default run's cases, every
# stage x every signal labelled slow.
headfit_add_e2e_program(interrupt_test FAST "InterruptTest.*" SLOW "InterruptSlowTest.*"
                        FAST_TIMEOUT 600)

# The synthetic-photo regression suite: the default run's cases, the others
# labelled slow.
headfit_add_e2e_program(e2e_test FAST "E2eTest.*" SLOW "Suite/E2eSlowTest.*:SeedSweepSlowTest.*"
                        FAST_TIMEOUT 900)

# A model without landmarks: option errors in the default run, the binding
# by detection (rendering, dlib) labelled slow.
headfit_add_e2e_program(any_model_test FAST "AnyModelTest.*" SLOW "AnyModelSlowTest.*"
                        FAST_TIMEOUT 300)

# Photos stored turned (EXIF orientation): ingest and landmarks in the
# default run, the whole chain at 90, 180 and 270 degrees labelled slow.
headfit_add_e2e_program(orientation_test FAST "OrientationTest.*"
                        SLOW "Turned/OrientationSlowTest.*" FAST_TIMEOUT 600
                        LIBS headfit_calibration headfit_image_codec)

# The report in headless Chromium (Debian's chromium package).
headfit_add_test(NAME report_test
  SOURCES report_test.cc test_util.cc
  LIBS headfit_core headfit_image_codec opencv_core
  LABELS e2e)
target_compile_definitions(report_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
add_dependencies(report_test headfit)

# `cmake --install` into a temporary prefix, run from elsewhere after a move
# (a few seconds: label e2e, in the default run).
headfit_add_test(NAME install_test
  SOURCES install_test.cc
  LIBS headfit_core
  LABELS e2e)
if(TARGET install_test)
  add_dependencies(install_test headfit headfit_blackbox_example)
  target_compile_definitions(install_test PRIVATE HEADFIT_BINARY_DIR="${PROJECT_BINARY_DIR}"
                             HEADFIT_CMAKE_COMMAND="${CMAKE_COMMAND}")
endif()
