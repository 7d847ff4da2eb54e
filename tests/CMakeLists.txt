include(GoogleTest)

# Fast unit and physics tests (default run).
add_executable(regimemap_unit_tests
  test_restitution.cpp test_collisions.cpp test_neighbor_list.cpp test_energy.cpp
  test_lees_edwards.cpp test_steady_state.cpp test_params.cpp test_run_file.cpp
  test_contact_effects.cpp)
target_link_libraries(regimemap_unit_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
gtest_discover_tests(regimemap_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Steady-shear physics (published scalings, peer agreement): minutes, label "physics".
add_executable(regimemap_physics_tests test_shear_physics.cpp)
target_link_libraries(regimemap_physics_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
# one process, so points shared by several tests run once
add_test(NAME shear_physics COMMAND regimemap_physics_tests)
set_tests_properties(shear_physics PROPERTIES LABELS physics TIMEOUT 1500)
target_compile_definitions(regimemap_physics_tests PRIVATE
  REGIMEMAP_REFERENCE="${CMAKE_SOURCE_DIR}/../shared/reference/peer_linear.json")

# The command line as a user runs it (exit codes, messages, HDF5 file read by h5py).
add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract.sh
         $<TARGET_FILE:regimemap> ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(cli_contract PROPERTIES LABELS cli TIMEOUT 600)

# Controlled stress (issue 3): one process; the critical-state check is label "long".
add_executable(regimemap_stress_tests test_stress_control.cpp)
target_link_libraries(regimemap_stress_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
add_test(NAME stress_control COMMAND regimemap_stress_tests --gtest_filter=-StressControlLong.*)
set_tests_properties(stress_control PROPERTIES LABELS physics TIMEOUT 1500)
add_test(NAME stress_control_long COMMAND regimemap_stress_tests --gtest_filter=StressControlLong.*)
set_tests_properties(stress_control_long PROPERTIES LABELS long TIMEOUT 5400
                     ENVIRONMENT REGIMEMAP_LONG=1)
