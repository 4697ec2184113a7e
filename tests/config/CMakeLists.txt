# src/config: the scenario, daemon and plant-emulator loaders (YAML -> validated structs).
pdr_add_test(config_scenario_loader_test scenario_loader_test.cpp LIBS pdr::config)
target_compile_definitions(config_scenario_loader_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pdr_add_test(config_daemon_config_test daemon_config_test.cpp LIBS pdr::config)
target_compile_definitions(config_daemon_config_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pdr_add_test(config_plant_config_test plant_config_test.cpp LIBS pdr::config)
target_compile_definitions(config_plant_config_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Bad configs: extreme values of every numeric key, and mutated shipped files, through every loader
# and what the programs build from a config (config_cases.hpp), each case under a CPU-time budget.
if(TARGET pdr_offline_sim AND TARGET pdr_plant_emulator)
  add_library(pdr_config_cases STATIC config_cases.cpp)
  target_link_libraries(pdr_config_cases PUBLIC pdr::offline_sim pdr::plant_emulator pdr::config PRIVATE yaml-cpp)
  target_include_directories(pdr_config_cases PUBLIC ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(pdr_config_cases PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  pdr_target_defaults(pdr_config_cases)
  pdr_add_test(config_extreme_values_test extreme_values_test.cpp LIBS pdr_config_cases)
  # The in-range decades of every numeric key (1e-12..1e12 of either sign): a minute or two of CPU,
  # label soak (the Release stage only).
  pdr_add_test(config_decade_scan_test extreme_values_test.cpp LIBS pdr_config_cases LABELS soak)
  target_compile_definitions(config_decade_scan_test PRIVATE PDR_DECADE_SCAN)
  if(TARGET pdrd AND TARGET pdr-plant AND TARGET pdr-sim)
    pdr_add_test(config_bad_config_test bad_config_test.cpp mutator.cpp LIBS pdr_config_cases)
    target_compile_definitions(config_bad_config_test PRIVATE PDRD_EXE="$<TARGET_FILE:pdrd>" PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                               PDR_PLANT_EXE="$<TARGET_FILE:pdr-plant>" PDR_SIM_EXE="$<TARGET_FILE:pdr-sim>")
    add_dependencies(config_bad_config_test pdrd pdr-plant pdr-sim)
  endif()
endif()
pdr_add_test(config_canopen_section_test canopen_section_test.cpp LIBS pdr::config)
