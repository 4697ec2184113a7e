# src/config: the scenario, daemon and plant-emulator loaders (YAML -> validated structs).
pdr_add_test(config_scenario_loader_test scenario_loader_test.cpp LIBS pdr::config)
target_compile_definitions(config_scenario_loader_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pdr_add_test(config_daemon_config_test daemon_config_test.cpp LIBS pdr::config)
target_compile_definitions(config_daemon_config_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
pdr_add_test(config_plant_config_test plant_config_test.cpp LIBS pdr::config)
target_compile_definitions(config_plant_config_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
