cmake_minimum_required(VERSION 3.22)
project(regimemap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3")
option(REGIMEMAP_NATIVE "Tune for the build machine (-march=native)" ON)
add_compile_options(-Wall -Wextra)
# Nothing reads errno after a math call; without it sqrt is one instruction (no domain-check
# branch) and loops with sqrt can vectorise. Results are unchanged (IEEE sqrt either way).
add_compile_options(-fno-math-errno)
if(REGIMEMAP_NATIVE)
  add_compile_options(-march=native)
endif()
# No floating-point contraction: a*b + c is rounded as written, never fused into one FMA where
# inlining happens to allow it (GCC's default in GNU mode). A run's digits then follow from the
# source and libm alone, not from the code around the force loop or the CPU's FMA units: a
# refactor of the engine can be checked to compute the same numbers (scripts/same-numbers.sh),
# and workers on other CPUs compute the same run to the same digits. Its cost is measured in
# bench/README.md ("Fewer compiled force loops, and contraction off").
add_compile_options(-ffp-contract=off)
# libFuzzer targets (tests/fuzz, clang only; scripts/fuzz.sh configures, builds and runs them):
# everything compiled with coverage for the fuzzer and with address and UB sanitizers
option(REGIMEMAP_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(REGIMEMAP_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# engine version: 0.1.0+<git sha>[-dirty], recorded with every result; regenerated at every
# build, so results never carry the sha of an older configure
add_custom_target(regimemap_version_header
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DPROJECT_VERSION=${PROJECT_VERSION}
          -DOUT=${CMAKE_BINARY_DIR}/generated/engine_version.h
          -P ${CMAKE_SOURCE_DIR}/cmake/engine_version.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/engine_version.h
  COMMENT "engine version")

find_package(OpenMP REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenSSL REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(GTest REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# engine/: pure computation
add_library(regimemap_engine STATIC
  engine/params.cpp engine/param_table.cpp engine/restitution.cpp engine/neighbor_list.cpp engine/steady_state.cpp
  engine/units.cpp engine/run.cpp engine/run_record.cpp engine/stress_control.cpp engine/run_linear.cpp engine/run_hertz.cpp engine/run_power.cpp
  engine/structure.cpp engine/run_cost.cpp engine/rate_independent_limit.cpp
  engine/shear_test.cpp engine/version.cpp)
target_include_directories(regimemap_engine PUBLIC ${CMAKE_SOURCE_DIR})
target_include_directories(regimemap_engine PRIVATE ${CMAKE_BINARY_DIR}/generated)
add_dependencies(regimemap_engine regimemap_version_header)
# The header is rewritten during the build that uses it; without this explicit dependency the
# first build after a commit could link the previous commit's version (seen 2026-12-21).
set_source_files_properties(engine/version.cpp PROPERTIES OBJECT_DEPENDS
                            ${CMAKE_BINARY_DIR}/generated/engine_version.h)
target_link_libraries(regimemap_engine PUBLIC OpenMP::OpenMP_CXX)

# schema/: canonical parameters, keys, request validation
add_library(regimemap_schema STATIC schema/canonical.cpp schema/params_openapi.cpp)
target_link_libraries(regimemap_schema PUBLIC regimemap_engine nlohmann_json::nlohmann_json
                      OpenSSL::Crypto)

# io/: run files (HDF5 + XDMF) and summary JSON
add_library(regimemap_io STATIC io/summary_json.cpp io/run_file.cpp io/checkpoint.cpp)
target_include_directories(regimemap_io PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(regimemap_io PUBLIC regimemap_schema ${HDF5_C_LIBRARIES})

# bench/: throughput measurement behind `regimemap bench`
add_library(regimemap_bench STATIC bench/shear_bench.cpp bench/core_latency.cpp)
target_link_libraries(regimemap_bench PUBLIC regimemap_engine nlohmann_json::nlohmann_json
                      PRIVATE Threads::Threads)

add_executable(regimemap cli/main.cpp cli/point_command.cpp cli/bench_command.cpp)
target_link_libraries(regimemap PRIVATE regimemap_io regimemap_bench CLI11::CLI11)
set_target_properties(regimemap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# Further layers each bring their own CMakeLists.txt (library, CLI sources); a layer's file adds
# its subcommand sources to the regimemap target with target_sources/target_link.
foreach(layer batch regime server worker web calibrate)
  if(EXISTS ${CMAKE_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()

# Every test is registered under tests/, after the layers so that their targets exist.
enable_testing()
add_subdirectory(tests)

if(REGIMEMAP_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
