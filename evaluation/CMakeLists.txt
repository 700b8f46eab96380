# Evaluation against the ground truth of synthetic photos (headfit eval):
# parameter errors and the meshes' distances, overall and per region. Above
# the models and the renderer, below the pipeline that reads the workspace.
add_library(headfit_evaluation evaluation.cc)
target_include_directories(headfit_evaluation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_evaluation PUBLIC headfit_core headfit_models headfit_render headfit_fitting)
# As the renderer: the same figures on every machine.
target_compile_options(headfit_evaluation PRIVATE -ffp-contract=off)

headfit_add_test(NAME evaluation_test
  SOURCES evaluation_test.cc
  LIBS headfit_evaluation headfit_render_testing)
