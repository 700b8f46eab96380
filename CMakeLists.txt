cmake_minimum_required(VERSION 3.25)
project(headfit VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HEADFIT_WERROR "Treat warnings as errors" OFF)
option(HEADFIT_SANITIZE "Build with AddressSanitizer + UBSan" OFF)
option(HEADFIT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(HEADFIT_FUZZ "Build the libFuzzer targets (clang only)" OFF)

add_compile_options(-Wall -Wextra)
if(HEADFIT_WERROR)
  add_compile_options(-Werror)
endif()
if(HEADFIT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  # A UBSan report stops the test (fails it) instead of scrolling past.
  add_compile_options(-fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
# Not imgcodecs: its Debian build loads ~120 libraries (GDAL, GDCM, poppler,
# ...) into every process, 0.2 s before main(); images go through
# render/image_codec.h. Targets link the components they use, not
# ${OpenCV_LIBS} (which names them all).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d features2d objdetect)
# Face landmarks (calibration/) and an independent JPEG encoder for tests.
find_package(dlib REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(Threads REQUIRED)
# Photo metadata (pipeline/image_info.cc): libexif for JPEG's EXIF, libtiff
# (also render/'s decoder) for TIFF files' tags.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBEXIF REQUIRED IMPORTED_TARGET libexif)
find_package(TIFF REQUIRED)
if(HEADFIT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
  # All executables of label `unit` (what `scripts/setup.sh sanitize` builds).
  add_custom_target(headfit_unit_tests)
endif()

include(GNUInstallDirs)
# bin -> share/headfit, the way FindDataFile (core/data_dir.h) goes from the
# running executable to its installed data.
file(RELATIVE_PATH HEADFIT_INSTALL_DATA_RELATIVE ${CMAKE_INSTALL_FULL_BINDIR}
     ${CMAKE_INSTALL_FULL_DATADIR}/headfit)

# Absolute paths the tests use to find the repository and ../shared (and,
# last, the programs their data when run from the build folder).
set(HEADFIT_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
add_compile_definitions(HEADFIT_VERSION="${PROJECT_VERSION}"
                        HEADFIT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# headfit_add_test(NAME name SOURCES ... LIBS ... [LABELS ...])
function(headfit_add_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT HEADFIT_BUILD_TESTS)
    return()
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} headfit_testing GTest::gtest GTest::gtest_main)
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  if("unit" IN_LIST T_LABELS)
    add_dependencies(headfit_unit_tests ${T_NAME})
  endif()
  gtest_discover_tests(${T_NAME} PROPERTIES LABELS "${T_LABELS}"
                       WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                       DISCOVERY_TIMEOUT 60)
endfunction()

# Layers: core <- models <- render, calibration, fitting <- pipeline.
add_subdirectory(core)
add_subdirectory(models)
add_subdirectory(fitting)
add_subdirectory(render)
add_subdirectory(evaluation)
add_subdirectory(calibration)
add_subdirectory(pipeline)
if(HEADFIT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
add_subdirectory(fuzz)

# `cmake --install build --prefix P`: the command line, the black-box example
# it finds beside itself, and the data FindDataFile looks for under
# P/share/headfit (the same layout as the source tree). Tests, bench, fuzz
# and the model tools stay in the build. dlib's and OpenCV's data files are
# Debian's (/usr/share), named in configs/default.yaml.
install(TARGETS headfit headfit_blackbox_example RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
set(HEADFIT_DATA_DESTINATION ${CMAKE_INSTALL_DATADIR}/headfit)
install(FILES configs/default.yaml configs/lad_landmarks.json
        DESTINATION ${HEADFIT_DATA_DESTINATION}/configs)
install(DIRECTORY sample_data/model sample_data/blackbox
        DESTINATION ${HEADFIT_DATA_DESTINATION}/sample_data)

# `cpack -G DEB` in the build folder: a .deb installing into /usr.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME headfit)
set(CPACK_PACKAGE_CONTACT "headfit maintainers <headfit@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Fits a parametric head model's parameters to photos of a head")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Run-time programs and data, not libraries dpkg-shlibdeps can see.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "colmap, libdlib-data, opencv-data")
include(CPack)
