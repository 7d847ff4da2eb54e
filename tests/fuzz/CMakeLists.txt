# libFuzzer target for what the server parses from strangers: request bodies (JSON, nesting
# limit, point and map validation) and calibration data (CSV). Not part of CI: scripts/fuzz.sh.
add_executable(regimemap_fuzz_requests fuzz_requests.cpp)
target_link_options(regimemap_fuzz_requests PRIVATE -fsanitize=fuzzer)
target_link_libraries(regimemap_fuzz_requests PRIVATE regimemap_server)
