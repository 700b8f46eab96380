# calibration module: landmarks (dlib, annotations), COLMAP reconstruction,
# landmark triangulation and metric scale; later the calibrate stage.
find_package(dlib REQUIRED)
find_package(SQLite3 REQUIRED)

add_library(headfit_calibration
  colmap_model.cc
  colmap_runner.cc
  face_mask.cc
  landmark_detector.cc
  landmarks.cc
  metric_scale.cc
  reconstruction.cc
  triangulation.cc
)
target_include_directories(headfit_calibration PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_calibration
  PUBLIC headfit_core headfit_models ${OpenCV_LIBS}
  PRIVATE Ceres::ceres dlib::dlib SQLite::SQLite3)

headfit_add_test(NAME calibration_test
  SOURCES colmap_model_test.cc face_mask_test.cc landmarks_test.cc
          triangulation_test.cc metric_scale_test.cc
  LIBS headfit_calibration)

# dlib on a real photo, COLMAP on rendered scenes: seconds to minutes.
headfit_add_test(NAME calibration_slow_test
  SOURCES landmark_detector_test.cc colmap_runner_test.cc
  LIBS headfit_calibration
  LABELS slow)
