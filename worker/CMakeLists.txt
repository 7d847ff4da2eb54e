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
