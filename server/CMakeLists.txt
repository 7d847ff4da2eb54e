# server/: the regime-map service (issue 5): `regimemap serve`, its HTTP API and the SQLite queue
# and cache (server/store/: the store and its migrations, the server's alone). worker/ adds the
# worker and the HTTP client.
find_package(Threads REQUIRED)
find_package(Boost 1.81 REQUIRED CONFIG COMPONENTS headers)  # header-only: Asio, Beast

# Text files compiled into the program (SQL migrations, the OpenAPI document).
set(REGIMEMAP_EMBED_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake)
function(regimemap_embed out symbol)
  string(REPLACE ";" "|" joined "${ARGN}")
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DSYMBOL=${symbol} "-DFILES=${joined}"
            -P ${REGIMEMAP_EMBED_SCRIPT}
    DEPENDS ${ARGN} ${REGIMEMAP_EMBED_SCRIPT}
    COMMENT "Embedding ${symbol}" VERBATIM)
endfunction()

# server/store: the queue and cache; migrations from server/store/migrations/NNN_name.sql
file(GLOB REGIMEMAP_MIGRATIONS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/store/migrations/*.sql)
# they lived in schema/migrations/ until issue 37: one added there (a branch from before the
# move) would be silently left out of the program
file(GLOB REGIMEMAP_OLD_MIGRATIONS ${CMAKE_SOURCE_DIR}/schema/migrations/*.sql)
if(REGIMEMAP_OLD_MIGRATIONS)
  message(FATAL_ERROR "SQL migrations live in server/store/migrations/ (issue 37); move "
                      "${REGIMEMAP_OLD_MIGRATIONS} there")
endif()
list(SORT REGIMEMAP_MIGRATIONS)
regimemap_embed(${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.cpp migration_files
                ${REGIMEMAP_MIGRATIONS})
add_library(regimemap_store STATIC ${CMAKE_CURRENT_SOURCE_DIR}/store/store.cpp
            ${CMAKE_CURRENT_BINARY_DIR}/migrations_embedded.cpp)
target_link_libraries(regimemap_store PUBLIC regimemap_schema SQLite::SQLite3)

regimemap_embed(${CMAKE_CURRENT_BINARY_DIR}/openapi_embedded.cpp openapi_files
                ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json)
add_library(regimemap_server STATIC
  api.cpp api_util.cpp views.cpp api_points.cpp api_maps.cpp api_runs.cpp api_worker.cpp
  api_static.cpp classify_point.cpp db_thread.cpp http_server.cpp metrics.cpp requests.cpp serve.cpp
  supervisor.cpp spawn.cpp slurm.cpp study_processes.cpp calibrations.cpp yield_loci.cpp
  rheology.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/openapi_embedded.cpp)
# io: GET /api/v1/runs/{key}/timeseries reads the run files back (the page plots them)
target_link_libraries(regimemap_server PUBLIC regimemap_store regimemap_regime regimemap_io
                      regimemap_calibrate regimemap_yieldlocus_simulate Boost::headers
                      Threads::Threads)
target_compile_definitions(regimemap_server PRIVATE
  REGIMEMAP_DEFAULT_WEB_DIR="${CMAKE_SOURCE_DIR}/web")

target_sources(regimemap PRIVATE ${CMAKE_SOURCE_DIR}/cli/serve_command.cpp)
target_link_libraries(regimemap PRIVATE regimemap_server)
