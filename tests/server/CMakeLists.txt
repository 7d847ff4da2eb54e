# tests/server/: the service's tests, registered here (issue 37: tests live under tests/) and
# added from tests/CMakeLists.txt after the layers, so the server's targets exist.
include(GoogleTest)

# Service tests (label "service"): the store against a real SQLite file, and `regimemap serve`
# with real worker processes over loopback HTTP. Tiny runs; the whole label takes ~2 minutes.
if(TARGET regimemap_server)
  add_executable(regimemap_service_tests
    ${CMAKE_CURRENT_SOURCE_DIR}/test_store.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/test_requests.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/test_service.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/test_hardening.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/test_yield_loci.cpp)
  target_link_libraries(regimemap_service_tests PRIVATE regimemap_server regimemap_http_client
                        regimemap_io GTest::gtest GTest::gtest_main)
  target_compile_definitions(regimemap_service_tests PRIVATE
    REGIMEMAP_EXE="$<TARGET_FILE:regimemap>" REGIMEMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(regimemap_service_tests regimemap)
  # tests named Long* (tens of seconds) are label long instead (a list of labels does not pass
  # through gtest_discover_tests PROPERTIES): out of the default run and of -L service
  gtest_discover_tests(regimemap_service_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-*.Long*"
                       PROPERTIES LABELS service TIMEOUT 300)
  gtest_discover_tests(regimemap_service_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "*.Long*"
                       PROPERTIES LABELS long TIMEOUT 600)

  # Slurm as the executor, on a single-node cluster the tests start (scripts/slurm-local.sh)
  add_executable(regimemap_slurm_tests ${CMAKE_CURRENT_SOURCE_DIR}/test_slurm.cpp)
  target_link_libraries(regimemap_slurm_tests PRIVATE regimemap_server regimemap_http_client
                        regimemap_io GTest::gtest GTest::gtest_main)
  target_compile_definitions(regimemap_slurm_tests PRIVATE
    REGIMEMAP_EXE="$<TARGET_FILE:regimemap>" REGIMEMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(regimemap_slurm_tests regimemap)
  # one process: the cluster starts once for all four
  add_test(NAME slurm COMMAND regimemap_slurm_tests)
  set_tests_properties(slurm PROPERTIES LABELS slurm TIMEOUT 900 RUN_SERIAL TRUE)
endif()

# Load generator for server/bench_service.sh (a benchmark, not a test).
add_executable(regimemap_service_load ${CMAKE_CURRENT_SOURCE_DIR}/service_load.cpp)
target_link_libraries(regimemap_service_load PRIVATE regimemap_http_client)
