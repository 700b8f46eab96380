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

# Interrupt safety (tests/interrupt_test.cc): one case in the default run
# (label e2e), every stage x every signal labelled slow.
if(HEADFIT_BUILD_TESTS)
  add_executable(interrupt_test interrupt_test.cc test_util.cc)
  target_link_libraries(interrupt_test PRIVATE headfit_core headfit_testing GTest::gtest
                        GTest::gtest_main)
  target_compile_definitions(interrupt_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
  add_dependencies(interrupt_test headfit)
  gtest_discover_tests(interrupt_test TEST_FILTER "InterruptTest.*" TEST_LIST interrupt_fast_tests
                       PROPERTIES LABELS e2e TIMEOUT 600
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(interrupt_test TEST_FILTER "InterruptSlowTest.*"
                       TEST_LIST interrupt_slow_tests
                       PROPERTIES LABELS slow TIMEOUT 3600
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endif()

# The synthetic-photo regression suite: one case in the default run (label
# e2e), the others labelled slow.
if(HEADFIT_BUILD_TESTS)
  add_executable(e2e_test e2e_test.cc test_util.cc)
  target_link_libraries(e2e_test PRIVATE headfit_core headfit_testing GTest::gtest GTest::gtest_main)
  target_compile_definitions(e2e_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
  add_dependencies(e2e_test headfit)
  gtest_discover_tests(e2e_test TEST_FILTER "E2eTest.*" TEST_LIST e2e_fast_tests
                       PROPERTIES LABELS e2e TIMEOUT 900
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(e2e_test TEST_FILTER "Suite/E2eSlowTest.*" TEST_LIST e2e_slow_tests
                       PROPERTIES LABELS slow TIMEOUT 1800
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endif()

# The report in headless Chromium (Debian's chromium package).
headfit_add_test(NAME report_test
  SOURCES report_test.cc test_util.cc
  LIBS headfit_core headfit_image_codec opencv_core
  LABELS e2e)
target_compile_definitions(report_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
add_dependencies(report_test headfit)

# Photos stored turned (EXIF orientation): one case in the default run, the
# whole chain at 90, 180 and 270 degrees labelled slow.
if(HEADFIT_BUILD_TESTS)
  add_executable(orientation_test orientation_test.cc test_util.cc)
  target_link_libraries(orientation_test PRIVATE headfit_calibration headfit_image_codec
                        headfit_testing GTest::gtest GTest::gtest_main)
  target_compile_definitions(orientation_test PRIVATE
                             HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
  add_dependencies(orientation_test headfit)
  gtest_discover_tests(orientation_test TEST_FILTER "OrientationTest.*"
                       TEST_LIST orientation_fast_tests
                       PROPERTIES LABELS e2e TIMEOUT 600
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(orientation_test TEST_FILTER "Turned/OrientationSlowTest.*"
                       TEST_LIST orientation_slow_tests
                       PROPERTIES LABELS slow TIMEOUT 1800
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} DISCOVERY_TIMEOUT 60)
endif()
