# libFuzzer targets for what the server parses from strangers: request bodies (JSON, nesting
# limit, point and map validation) and calibration data (CSV), and the HTTP bytes of a
# connection as a session reads them (header, body, chunked trailers). scripts/fuzz.sh runs
# them; the CTests fuzz_http_target_build and fuzz_targets_build (tests/fuzz_build.sh) build them
# whenever clang is there.
# server/requests.cpp is compiled in directly rather than linking the server library: clang 14
# cannot assemble coroutines (api.cpp, http_server.cpp) with the fuzzer's coverage
# instrumentation ("Cannot represent a difference across sections"), and the fuzzer needs none.
add_executable(regimemap_fuzz_requests fuzz_requests.cpp ${CMAKE_SOURCE_DIR}/server/requests.cpp)
target_link_options(regimemap_fuzz_requests PRIVATE -fsanitize=fuzzer)
target_link_libraries(regimemap_fuzz_requests PRIVATE regimemap_calibrate regimemap_regime
                      regimemap_store)

find_package(Boost 1.81 REQUIRED CONFIG COMPONENTS headers)
add_executable(regimemap_fuzz_http fuzz_http.cpp)
target_include_directories(regimemap_fuzz_http PRIVATE ${CMAKE_SOURCE_DIR})
target_link_options(regimemap_fuzz_http PRIVATE -fsanitize=fuzzer)
target_link_libraries(regimemap_fuzz_http PRIVATE Boost::headers)
