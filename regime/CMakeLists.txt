# regime/: flow-regime classification and flow maps (issue 4): regimemap_regime, pure
# computation (classifier, map plan/assembly/boundaries, rheology fits, JSON/CSV). Its runs are
# run by batch/ (regimemap_batch).
find_package(Boost 1.81 REQUIRED CONFIG COMPONENTS headers)  # Boost.Math: Student-t

add_library(regimemap_regime STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/regime.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/classifier.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/flow_map.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/regime_json.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/rheology.cpp)
target_link_libraries(regimemap_regime PUBLIC regimemap_schema PRIVATE Boost::headers
                      Eigen3::Eigen)  # rheology fits: unsupported/NonLinearOptimization
# GCC 12 reports 232 false "may be used uninitialized" warnings inside avx512fintrin.h for
# Eigen's AVX-512 packets (-march=native on an AVX-512 CPU), here only; silenced for this file
# alone so the rest of the build stays -Wall -Wextra clean and meaningful.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/rheology.cpp PROPERTIES
                              COMPILE_OPTIONS -Wno-maybe-uninitialized)
endif()

# `regimemap classify` and `regimemap map`
target_sources(regimemap PRIVATE ${CMAKE_SOURCE_DIR}/cli/classify_command.cpp
                                 ${CMAKE_SOURCE_DIR}/cli/map_command.cpp
                                 ${CMAKE_SOURCE_DIR}/cli/rheology_command.cpp)
target_link_libraries(regimemap PRIVATE regimemap_regime regimemap_batch)
