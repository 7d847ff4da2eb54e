# batch/: runs a list of runs, J at a time in this process with a local summary cache, or on a
# server's queue (BatchOptions::elsewhere). Maps, rheology sweeps and calibrations hand their
# runs here; the worker's service_runs is the "elsewhere" side.
add_library(regimemap_batch STATIC ${CMAKE_CURRENT_SOURCE_DIR}/run_batch.cpp)
target_link_libraries(regimemap_batch PUBLIC regimemap_io)
