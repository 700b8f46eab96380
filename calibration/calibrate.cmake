# The calibrate stage's engine: rigid + non-rigid registration of the base
# model O to the reconstruction (owned by the calibrate work, issue 7).
# Included from calibration/CMakeLists.txt.
add_library(headfit_calibrate
  ${CMAKE_CURRENT_LIST_DIR}/calibrate.cc
  ${CMAKE_CURRENT_LIST_DIR}/image_landmarks.cc
  ${CMAKE_CURRENT_LIST_DIR}/nonrigid.cc
  ${CMAKE_CURRENT_LIST_DIR}/oracle.cc
  ${CMAKE_CURRENT_LIST_DIR}/reconstruct_files.cc
  ${CMAKE_CURRENT_LIST_DIR}/rigid_alignment.cc
  ${CMAKE_CURRENT_LIST_DIR}/silhouette.cc
  ${CMAKE_CURRENT_LIST_DIR}/view.cc
)
target_include_directories(headfit_calibrate PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_calibrate
  PUBLIC headfit_core headfit_models
  PRIVATE Ceres::ceres)
# CHOLMOD's supernodal Cholesky (SuiteSparse, already pulled in by Ceres)
# factorises the non-rigid system several times faster than Eigen's
# SimplicialLDLT, which remains the fallback.
find_path(HEADFIT_CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(HEADFIT_CHOLMOD_LIBRARY cholmod)
if(HEADFIT_CHOLMOD_INCLUDE_DIR AND HEADFIT_CHOLMOD_LIBRARY)
  target_include_directories(headfit_calibrate SYSTEM PRIVATE ${HEADFIT_CHOLMOD_INCLUDE_DIR})
  target_link_libraries(headfit_calibrate PRIVATE ${HEADFIT_CHOLMOD_LIBRARY})
  target_compile_definitions(headfit_calibrate PRIVATE HEADFIT_HAVE_CHOLMOD=1)
endif()

headfit_add_test(NAME calibrate_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/rigid_alignment_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/nonrigid_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/calibrate_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/silhouette_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/oracle_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/reconstruct_files_test.cc
          ${CMAKE_CURRENT_LIST_DIR}/image_landmarks_test.cc
  LIBS headfit_calibrate)

# Non-rigid accuracy on a synthetic head: several seconds. (headfit_calibration,
# test only: its triangulation makes the 3D landmarks from noisy 2D ones.)
headfit_add_test(NAME calibrate_slow_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/calibrate_slow_test.cc
  LIBS headfit_calibrate headfit_calibration
  LABELS slow)
