# calibrate/: measured data in, the residual traced to a missing effect, the report out (issue 7).
# The calibration loop: one Calibrator, its parts one file each (calibrate/calibrator.hpp).
set(REGIMEMAP_CALIBRATION_LOOP
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration_budget.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibrator_runs.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/comparison.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/error_model.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fitting.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/selection.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/diagnosis.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/limit_probe.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration_report.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration_plan.cpp
)
add_library(regimemap_calibrate STATIC
  ${REGIMEMAP_CALIBRATION_LOOP}
  ${CMAKE_CURRENT_SOURCE_DIR}/candidates.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/dataset.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/synthetic.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/report.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/yield_locus.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/yield_rows.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/simulated_yield_locus.cpp)
# regime: the Student-t quantile of simulated_yield_locus
target_link_libraries(regimemap_calibrate PUBLIC regimemap_batch regimemap_regime Eigen3::Eigen)

# `regimemap yieldlocus --simulate`, its settings' table and planning: a library, since the
# server plans a POST /api/v1/yieldloci request with the same code (server/yield_loci.cpp)
add_library(regimemap_yieldlocus_simulate STATIC ${CMAKE_SOURCE_DIR}/cli/yieldlocus_simulate.cpp)
target_link_libraries(regimemap_yieldlocus_simulate PUBLIC regimemap_calibrate CLI11::CLI11)

# `regimemap calibrate`, `regimemap synthesize` and `regimemap yieldlocus`
target_sources(regimemap PRIVATE ${CMAKE_SOURCE_DIR}/cli/calibrate_command.cpp)
target_link_libraries(regimemap PRIVATE regimemap_calibrate regimemap_yieldlocus_simulate)
# GCC 12 reports uninitialised lanes inside its own AVX-512 intrinsics when Eigen's small
# matrix code is built with -march=native; the warning is in the compiler's headers, not here.
# (The calibration loop's files all include Eigen through calibrate/calibrator.hpp.)
set_source_files_properties(${REGIMEMAP_CALIBRATION_LOOP}
                            ${CMAKE_CURRENT_SOURCE_DIR}/yield_locus.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/simulated_yield_locus.cpp PROPERTIES
                            COMPILE_OPTIONS -Wno-maybe-uninitialized)
