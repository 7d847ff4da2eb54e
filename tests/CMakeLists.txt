include(GoogleTest)

# the regime layer's tests and the service's (their own CMakeLists.txt; this folder is added after
# the layers, so every library target exists here)
add_subdirectory(regime)
add_subdirectory(server)

# Fast unit and physics tests (default run).
add_executable(regimemap_unit_tests
  test_restitution.cpp test_collisions.cpp test_neighbor_list.cpp test_energy.cpp
  test_lees_edwards.cpp test_steady_state.cpp test_params.cpp test_param_table.cpp test_run_file.cpp
  test_contact_effects.cpp test_checkpoint.cpp test_structure.cpp test_rate_limit.cpp)
target_link_libraries(regimemap_unit_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
gtest_discover_tests(regimemap_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Capillary cohesion (issue 33 section 4) and the laws every registered contact model keeps:
# label unit, the sheared wet packing (three runs of N = 200, about 20 s) label physics.
add_executable(regimemap_capillary_tests test_capillary.cpp)
target_link_libraries(regimemap_capillary_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
gtest_discover_tests(regimemap_capillary_tests DISCOVERY_TIMEOUT 60 TEST_FILTER -CapillaryShear.*
                     PROPERTIES LABELS unit)
add_test(NAME capillary_shear COMMAND regimemap_capillary_tests --gtest_filter=CapillaryShear.*)
set_tests_properties(capillary_shear PROPERTIES LABELS physics TIMEOUT 300)

# Steady-shear physics (published scalings, peer agreement): minutes, label "physics".
add_executable(regimemap_physics_tests test_shear_physics.cpp)
target_link_libraries(regimemap_physics_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
# one process, so points shared by several tests run once. The spatial-sort check (N = 1023
# against 1024, sort on and off: 168 s of the 504 s) is label long, to keep the default run under
# 20 minutes on 2 cores (the clean-clone run of 2026-12-21 took 1444 s with it).
set(REGIMEMAP_PHYSICS_LONG "ShearPhysics.SpatialSortLeavesSteadyStressUnchanged")
add_test(NAME shear_physics COMMAND regimemap_physics_tests
         --gtest_filter=-${REGIMEMAP_PHYSICS_LONG})
set_tests_properties(shear_physics PROPERTIES LABELS physics TIMEOUT 1500)
add_test(NAME shear_physics_long COMMAND regimemap_physics_tests
         --gtest_filter=${REGIMEMAP_PHYSICS_LONG})
set_tests_properties(shear_physics_long PROPERTIES LABELS "physics;long" TIMEOUT 1500)
target_compile_definitions(regimemap_physics_tests PRIVATE
  REGIMEMAP_REFERENCE="${CMAKE_CURRENT_SOURCE_DIR}/peer/reference/peer_linear.json")

# Peer checks against a real LAMMPS (Debian's lmp, installed by scripts/install-deps.sh --test):
# the same dense steady shear in both codes at N = 1100 (the spatially sorted path), start-up 3
# and 10 strain of shear; tau_yy and tau_xy within 3% + 2 combined s.e. (tests/peer/, docs/PEER.md).
# nu = 0.62: jammed, where one run's batch-means error is honest (packings scatter by ~1%; at
# 0.58-0.6 they scatter by 3-5%, which one run per code cannot resolve); the sort defect of
# issue 15 moved it by 7-10%.
find_program(REGIMEMAP_LMP lmp)
foreach(law linear hertz)
  add_test(NAME peer_lammps_${law}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/peer/lammps_peer.py case
                   --regimemap $<TARGET_FILE:regimemap> --law ${law} --nu 0.62 --kstar 1e5
                   --particles 1100 --strain 10 --workdir ${CMAKE_CURRENT_BINARY_DIR}/peer_${law}
                   --json ${CMAKE_CURRENT_BINARY_DIR}/peer_${law}/result.json --check)
  set_tests_properties(peer_lammps_${law} PROPERTIES LABELS peer TIMEOUT 900
                       ENVIRONMENT LMP=${REGIMEMAP_LMP})
endforeach()

# The speed guard (issue 34): the engine and the same LAMMPS timed on the same problem in the
# same run (Hertz + Mindlin, N 8000, nu 0.6, one thread, bench/peer_lammps.py; about 20 s each
# after a shared steady state), failing when LAMMPS / ours falls below 3. A ratio of two codes
# holds across machines; an absolute time does not. RUN_SERIAL: nothing else runs beside it.
add_test(NAME peer_speed_ratio
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/bench/peer_lammps.py
                 --regimemap $<TARGET_FILE:regimemap> --particles 8000 --steps 6000
                 --ours-steps 25000 --rounds 1 --serial-only --min-ratio 3
                 --workdir ${CMAKE_CURRENT_BINARY_DIR}/peer_speed)
set_tests_properties(peer_speed_ratio PROPERTIES LABELS peer TIMEOUT 600 RUN_SERIAL TRUE
                     ENVIRONMENT LMP=${REGIMEMAP_LMP})

# One fact, one place (issue 37): no section of a docs/ or README file repeated in another, no
# link or "path.md, \"Heading\"" reference to a missing file or heading; a second, label unit.
add_test(NAME docs_one_place COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_docs.py
         ${CMAKE_SOURCE_DIR})
set_tests_properties(docs_one_place PROPERTIES LABELS unit TIMEOUT 60)

# The command line as a user runs it (exit codes, messages, HDF5 file read by h5py).
add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract.sh
         $<TARGET_FILE:regimemap> ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(cli_contract PROPERTIES LABELS cli TIMEOUT 600)

# The libFuzzer targets keep building (issue 35; skipped without clang and libFuzzer): the HTTP
# one in the default run (one file), both under label long (the requests target compiles the
# libraries with the sanitizers: 14 min the first time on 2 busy cores, seconds with ccache).
add_test(NAME fuzz_http_target_build COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_build.sh
         ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR} http)
set_tests_properties(fuzz_http_target_build PROPERTIES LABELS "service;fuzz" TIMEOUT 600
                     SKIP_RETURN_CODE 77)
add_test(NAME fuzz_targets_build COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_build.sh
         ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR} all)
set_tests_properties(fuzz_targets_build PROPERTIES LABELS "fuzz;long" TIMEOUT 3600
                     SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

# Controlled stress (issue 3): one process. Its critical-state check (nu independent of k* at
# fixed t*) was withdrawn as mis-posed; the critical state is regime/'s rheology_critical_state.
add_executable(regimemap_stress_tests test_stress_control.cpp)
target_link_libraries(regimemap_stress_tests PRIVATE regimemap_io GTest::gtest GTest::gtest_main)
add_test(NAME stress_control COMMAND regimemap_stress_tests)
set_tests_properties(stress_control PROPERTIES LABELS physics TIMEOUT 1500)

# The flow-map page (issue 6): headless Chromium (Debian's chromium, driven by playwright-core
# from tests/web/node_modules, installed by scripts/install-deps.sh --test) against a real
# `regimemap serve` with two workers; ~20 s. Screenshots and downloads: test-artifacts/web/.
find_program(REGIMEMAP_NODE node)
find_program(REGIMEMAP_CHROMIUM NAMES chromium chromium-browser)
add_test(NAME web_flowmap
         COMMAND ${REGIMEMAP_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/web/flowmap.test.mjs
                 --exe $<TARGET_FILE:regimemap> --web ${CMAKE_SOURCE_DIR}/web
                 --artifacts ${CMAKE_BINARY_DIR}/test-artifacts/web --chromium ${REGIMEMAP_CHROMIUM})
set_tests_properties(web_flowmap PROPERTIES LABELS web TIMEOUT 300)

# The shear-tester evaluation: yield loci, Mohr circles, the tester's export (label unit)
add_executable(regimemap_yield_locus_tests test_yield_locus.cpp)
target_link_libraries(regimemap_yield_locus_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
gtest_discover_tests(regimemap_yield_locus_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Points of shear to failure as calibration rows (issue 33 §3): parsing, the export's rows and
# the budget are label unit; the prediction by the shear-cell protocol runs small cells (N 60),
# label calibration (17 s and 41 s on 2 loaded cores)
add_executable(regimemap_yield_rows_tests test_yield_rows.cpp)
target_link_libraries(regimemap_yield_rows_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
gtest_discover_tests(regimemap_yield_rows_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "YieldRows.*"
                     PROPERTIES LABELS unit)
gtest_discover_tests(regimemap_yield_rows_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "YieldRowsSim.*"
                     PROPERTIES LABELS calibration TIMEOUT 300)
# a small blind calibration of hidden capillary bridges and of the dry set: minutes, label long
# (one label: a list does not pass through gtest_discover_tests PROPERTIES, and "calibration;long"
# arrived as calibration alone, in the default run)
gtest_discover_tests(regimemap_yield_rows_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "YieldRowsLong.*" PROPERTIES LABELS long TIMEOUT 3600)

# The calibration's one table of candidates (label unit)
add_executable(regimemap_candidates_tests test_candidates.cpp)
target_link_libraries(regimemap_candidates_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
target_compile_definitions(regimemap_candidates_tests PRIVATE
  REGIMEMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(regimemap_candidates_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Calibration against data sets with a hidden effect (issue 7): one process, runs cached in the
# build tree between tests; label "calibration" (in the default run, ~5 min on 2 cores).
add_executable(regimemap_calibration_tests test_calibration.cpp)
target_link_libraries(regimemap_calibration_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
# (it includes Eigen through calibrate/calibrator.hpp: GCC 12's AVX-512 false warning,
# calibrate/CMakeLists.txt)
target_compile_options(regimemap_calibration_tests PRIVATE -Wno-maybe-uninitialized)
target_compile_definitions(regimemap_calibration_tests PRIVATE
  REGIMEMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  REGIMEMAP_TEST_CACHE="${CMAKE_BINARY_DIR}/test-cache/calibration"
  REGIMEMAP_TEST_ARTIFACTS="${CMAKE_BINARY_DIR}/test-artifacts/calibration")
# noise only and a wrong declared mu move to label long: the power set below covers both on 12
# rows, and with the per-row error model (two packings everywhere) the default run needs room;
# so does the effect outside the candidates (107 s), and the tester rows inside the
# rate-independent limit (Hertz glass at k* 3e8, its probe at 3e10: 7 CPU-minutes)
set(REGIMEMAP_CALIBRATION_LONG "Calibration.NoiseOnlyAdoptsNoEffect:Calibration.WrongBaseFrictionIsRefittedWithoutAnEffect:Calibration.EffectOutsideTheCandidatesIsReportedAsUnexplained:Calibration.TesterRowsAreSimulatedInsideTheRateIndependentLimitAndProbed")
add_test(NAME calibration COMMAND regimemap_calibration_tests
         --gtest_filter=-${REGIMEMAP_CALIBRATION_LONG})
set_tests_properties(calibration PROPERTIES LABELS calibration TIMEOUT 1800)
add_test(NAME calibration_long COMMAND regimemap_calibration_tests
         --gtest_filter=${REGIMEMAP_CALIBRATION_LONG})
set_tests_properties(calibration_long PROPERTIES LABELS "calibration;long" TIMEOUT 1800)
# The calibration's power (issue 21): 12-row data sets, every candidate, the run budget; label
# "long" (about 10 min a test on 2 cores).
add_executable(regimemap_calibration_power_tests test_calibration_power.cpp)
target_link_libraries(regimemap_calibration_power_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
target_compile_definitions(regimemap_calibration_power_tests PRIVATE
  REGIMEMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  REGIMEMAP_TEST_CACHE="${CMAKE_BINARY_DIR}/test-cache/calibration"
  REGIMEMAP_TEST_ARTIFACTS="${CMAKE_BINARY_DIR}/test-artifacts/calibration")
add_test(NAME calibration_power COMMAND regimemap_calibration_power_tests
         --gtest_filter=-Settings/*)
set_tests_properties(calibration_power PROPERTIES LABELS "calibration;long" TIMEOUT 7200)
# the worked example at 12 settings (N 200/250/500 x seed 1/2 x max strain 20/30): hours
add_test(NAME calibration_example_settings COMMAND regimemap_calibration_power_tests
         --gtest_filter=Settings/*)
set_tests_properties(calibration_example_settings PROPERTIES LABELS "calibration;long"
                     TIMEOUT 21600)

# The shear-cell protocol (issue 33 §2): preshear, lower the load, shear to failure, replicas
# and the locus; small cells, each test under a minute; the peak rule alone is label unit.
add_executable(regimemap_shear_test_tests test_shear_test.cpp)
target_link_libraries(regimemap_shear_test_tests PRIVATE regimemap_calibrate GTest::gtest
                      GTest::gtest_main)
gtest_discover_tests(regimemap_shear_test_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "ShearTest.*"
                     PROPERTIES LABELS calibration TIMEOUT 120)
gtest_discover_tests(regimemap_shear_test_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "ShearTestPeakRule.*" TEST_SUFFIX "_unit" PROPERTIES LABELS unit)
