# calibration module: landmarks (dlib, annotations), COLMAP reconstruction,
# landmark triangulation and metric scale; later the calibrate stage.
find_package(SQLite3 REQUIRED)
# ArUco markers for the metric scale (OpenCV contrib, Debian libopencv-contrib-dev).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc objdetect aruco features2d calib3d)

add_library(headfit_calibration
  colmap_model.cc
  colmap_runner.cc
  face_mask.cc
  feature_matching.cc
  guided_landmarks.cc
  head_segmentation.cc
  image_set.cc
  landmark_finder.cc
  landmark_detector.cc
  landmarks.cc
  metric_scale.cc
  reconstruction.cc
  triangulation.cc
)
target_include_directories(headfit_calibration PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_calibration
  PUBLIC headfit_core headfit_models headfit_image_codec opencv_core opencv_imgproc
  PRIVATE opencv_objdetect opencv_aruco opencv_features2d opencv_calib3d
          Ceres::ceres dlib::dlib SQLite::SQLite3)

headfit_add_test(NAME calibration_test
  SOURCES colmap_model_test.cc colmap_tracks_test.cc face_mask_test.cc image_set_test.cc
          feature_matching_test.cc guided_landmarks_test.cc
          landmarks_test.cc
          triangulation_test.cc metric_scale_test.cc head_segmentation_test.cc
  # headfit_render (a sibling module, test only): synthetic heads with a true
  # coverage mask for the segmentation accuracy tests; SQLite to build a
  # COLMAP database by hand.
  LIBS headfit_calibration headfit_render SQLite::SQLite3)

# dlib on a real photo, COLMAP on rendered scenes: seconds to minutes.
headfit_add_test(NAME calibration_slow_test
  SOURCES landmark_detector_test.cc colmap_runner_test.cc
  LIBS headfit_calibration
  LABELS slow)
include(${CMAKE_CURRENT_SOURCE_DIR}/calibrate.cmake)
# The pipeline links headfit_calibration only; it brings the calibrate engine.
target_link_libraries(headfit_calibration PUBLIC headfit_calibrate)
