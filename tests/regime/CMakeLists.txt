# tests/regime/: the regime layer's tests (classifier, maps, rheology), registered here (issue 37:
# tests live under tests/); with their sources.
include(GoogleTest)

# Classifier, map and cache on constructed summaries: seconds, label "unit".
add_executable(regimemap_regime_tests
  ${CMAKE_CURRENT_SOURCE_DIR}/test_regime_classifier.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/test_regime_map.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/test_regime_rheology.cpp)
target_link_libraries(regimemap_regime_tests PRIVATE regimemap_regime regimemap_batch
                      GTest::gtest GTest::gtest_main)
gtest_discover_tests(regimemap_regime_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Classification of real runs (small N, short runs): one process so runs are shared; "physics".
add_executable(regimemap_regime_physics_tests ${CMAKE_CURRENT_SOURCE_DIR}/test_regime_physics.cpp)
target_link_libraries(regimemap_regime_physics_tests PRIVATE regimemap_regime regimemap_batch
                      GTest::gtest GTest::gtest_main)
add_test(NAME regime_physics COMMAND regimemap_regime_physics_tests)
set_tests_properties(regime_physics PROPERTIES LABELS physics TIMEOUT 900)

# Coverage of the slope's 90 % interval over 20 map points and 3 seed sets (~120 runs); "long".
add_executable(regimemap_regime_coverage_tests ${CMAKE_CURRENT_SOURCE_DIR}/test_regime_coverage.cpp)
target_link_libraries(regimemap_regime_coverage_tests PRIVATE regimemap_regime regimemap_batch
                      GTest::gtest GTest::gtest_main)
add_test(NAME regime_coverage COMMAND regimemap_regime_coverage_tests)
set_tests_properties(regime_coverage PROPERTIES LABELS long TIMEOUT 5400)

# `regimemap map` on a tiny grid: files, failed points, cache reuse; label "cli".
add_test(NAME regime_map_cli
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/map_cli.sh $<TARGET_FILE:regimemap>)
set_tests_properties(regime_map_cli PROPERTIES LABELS cli TIMEOUT 600)

# The cheap critical-state check on real runs (N = 500, I = 0.05 to 0.3, one seed; ~2 min on 2
# cores): label "physics". The full measurement is examples/rheology/run.sh (label long).
add_executable(regimemap_rheology_tests ${CMAKE_CURRENT_SOURCE_DIR}/test_rheology.cpp)
target_link_libraries(regimemap_rheology_tests PRIVATE regimemap_regime regimemap_batch
                      GTest::gtest GTest::gtest_main)
target_compile_definitions(regimemap_rheology_tests PRIVATE
                           REGIMEMAP_TEST_CACHE="${CMAKE_BINARY_DIR}/test-cache/rheology")
add_test(NAME rheology_runs COMMAND regimemap_rheology_tests)
set_tests_properties(rheology_runs PROPERTIES LABELS physics TIMEOUT 1200)

# The critical-state acceptance of issue 19 (hours on 2 cores): label "long". Its committed
# result is examples/rheology/ (docs/RHEOLOGY.md, "In short").
add_test(NAME rheology_critical_state
         COMMAND bash ${CMAKE_SOURCE_DIR}/examples/rheology/run.sh $<TARGET_FILE:regimemap>
                 ${CMAKE_BINARY_DIR}/rheology-critical-state)
set_tests_properties(rheology_critical_state PROPERTIES LABELS long TIMEOUT 21600)
