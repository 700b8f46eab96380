# The refinement: calibrate <-> fit rounds on values, below the workspace.
add_library(headfit_refinement refinement.cc uncertainty.cc)
target_include_directories(headfit_refinement PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_refinement
  PUBLIC headfit_core headfit_models headfit_calibrate headfit_fitting
  PRIVATE opencv_core opencv_imgproc)

# The pipeline: workspace, stages and the `headfit` command line.
add_library(headfit_pipeline
  calibrate_files.cc
  cmd_eval.cc
  cmd_fit.cc
  cmd_model.cc
  cli_util.cc
  cmd_run.cc
  cmd_synth.cc
  stage_calibrate.cc
  image_info.cc
  landmark_binding.cc
  options_registry.cc
  cmd_options.cc
  quality.cc
  stage_context.cc
  stage_fit.cc
  stage_ingest.cc
  stage_landmarks.cc
  stage_reconstruct.cc
  stage_report.cc
  workspace.cc
)
target_include_directories(headfit_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_pipeline
  PUBLIC headfit_core headfit_models
  PRIVATE headfit_refinement headfit_evaluation headfit_fitting headfit_render headfit_calibration headfit_calibrate
          CLI11::CLI11 headfit_image_codec opencv_core opencv_imgproc Threads::Threads
          PkgConfig::LIBEXIF TIFF::TIFF)  # image_info.cc

add_executable(headfit main.cc)
target_link_libraries(headfit PRIVATE headfit_pipeline CLI11::CLI11)
set_target_properties(headfit PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

headfit_add_test(NAME pipeline_test
  SOURCES calibrate_files_test.cc workspace_test.cc options_registry_test.cc
  LIBS headfit_pipeline headfit_calibration headfit_calibrate headfit_fitting headfit_render
       headfit_image_codec opencv_core dlib::dlib)  # dlib: JPEG test photos

headfit_add_test(NAME refinement_test
  SOURCES refinement_test.cc
  LIBS headfit_refinement)

headfit_add_test(NAME uncertainty_test
  SOURCES uncertainty_test.cc
  LIBS headfit_refinement)
