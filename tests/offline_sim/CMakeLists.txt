# tools/offline_sim: the simulation engine, its metrics, reports and the online retuning in the loop,
# on the shipped scenarios (tests/support/scenario_files.hpp).
pdr_add_test(sim_metrics_test metrics_test.cpp LIBS pdr::offline_sim)
pdr_add_test(sim_report_test report_test.cpp LIBS pdr::offline_sim)
# Labelled threaded (TSan too): simulate_all's thread pool and the certificate thread.
pdr_add_test(sim_simulation_test simulation_test.cpp LIBS pdr::offline_sim THREADED)
target_compile_definitions(sim_simulation_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Labelled threaded (TSan too): the retuner's FFT plans next to the certificate thread.
pdr_add_test(sim_retuning_test retuning_test.cpp LIBS pdr::offline_sim THREADED)
target_compile_definitions(sim_retuning_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# pdr-sim as a process: --check, and what it refuses before a run.
pdr_add_test(sim_exe_test pdr_sim_exe_test.cpp)
target_compile_definitions(sim_exe_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PDR_SIM_EXE="$<TARGET_FILE:pdr-sim>")
add_dependencies(sim_exe_test pdr-sim)
# pdr-identify: its engine on records written by the test, and the program (model block, plot).
pdr_add_test(sim_identify_test identify_test.cpp LIBS pdr::offline_sim)
target_compile_definitions(sim_identify_test PRIVATE PDR_IDENTIFY_EXE="$<TARGET_FILE:pdr-identify>"
                                                     PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(sim_identify_test pdr-identify)
