# libFuzzer target for what the server parses from strangers: request bodies (JSON, nesting
# limit, point and map validation) and calibration data (CSV). Not part of CI: scripts/fuzz.sh.
# server/requests.cpp is compiled in directly rather than linking the server library: clang 14
# cannot assemble coroutines (api.cpp, http_server.cpp) with the fuzzer's coverage
# instrumentation ("Cannot represent a difference across sections"), and the fuzzer needs none.
add_executable(regimemap_fuzz_requests fuzz_requests.cpp ${CMAKE_SOURCE_DIR}/server/requests.cpp)
target_link_options(regimemap_fuzz_requests PRIVATE -fsanitize=fuzzer)
target_link_libraries(regimemap_fuzz_requests PRIVATE regimemap_calibrate regimemap_regime
                      regimemap_store)
