# worker/: `regimemap worker` and the HTTP client it shares with the service tests (issue 5).
find_package(Threads REQUIRED)
find_package(Boost 1.81 REQUIRED CONFIG COMPONENTS headers)

add_library(regimemap_http_client STATIC http_client.cpp)
target_include_directories(regimemap_http_client PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(regimemap_http_client PUBLIC Boost::headers nlohmann_json::nlohmann_json
                      Threads::Threads)

add_library(regimemap_worker STATIC worker.cpp service_runs.cpp)
target_link_libraries(regimemap_worker PUBLIC regimemap_http_client regimemap_batch)

target_sources(regimemap PRIVATE ${CMAKE_SOURCE_DIR}/cli/worker_command.cpp)
target_link_libraries(regimemap PRIVATE regimemap_worker)

# Service tests (label "service"): the store against a real SQLite file, and `regimemap serve`
# with real worker processes over loopback HTTP. Tiny runs; the whole label takes ~2 minutes.
if(TARGET regimemap_server)
  include(GoogleTest)
  add_executable(regimemap_service_tests
    ${CMAKE_SOURCE_DIR}/tests/server/test_store.cpp
    ${CMAKE_SOURCE_DIR}/tests/server/test_requests.cpp
    ${CMAKE_SOURCE_DIR}/tests/server/test_service.cpp
    ${CMAKE_SOURCE_DIR}/tests/server/test_hardening.cpp)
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
  add_executable(regimemap_slurm_tests ${CMAKE_SOURCE_DIR}/tests/server/test_slurm.cpp)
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
add_executable(regimemap_service_load ${CMAKE_SOURCE_DIR}/tests/server/service_load.cpp)
target_link_libraries(regimemap_service_load PRIVATE regimemap_http_client)
