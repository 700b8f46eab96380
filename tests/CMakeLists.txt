# End-to-end tests that drive the `headfit` executable.
headfit_add_test(NAME cli_test
  SOURCES cli_test.cc test_util.cc
  LIBS headfit_core ${OpenCV_LIBS}
  LABELS e2e)
target_compile_definitions(cli_test PRIVATE HEADFIT_EXECUTABLE="$<TARGET_FILE:headfit>")
add_dependencies(cli_test headfit)
