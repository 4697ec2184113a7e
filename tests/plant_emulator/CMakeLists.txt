# tools/plant_emulator (pdr-plant): the emulator class on a FakeBus, its CSV writer, and the executable
# (exit codes, a UDP loopback run against a process); its config loader is tested in tests/config.
pdr_add_test(plant_emulator_test plant_emulator_test.cpp LIBS pdr::plant_emulator)
pdr_add_test(plant_emulator_csv_test sample_csv_test.cpp LIBS pdr::plant_emulator)
pdr_add_test(plant_emulator_canopen_slave_test canopen_slave_test.cpp LIBS pdr::plant_emulator)
pdr_add_test(plant_emulator_fault_command_test fault_command_test.cpp LIBS pdr::plant_emulator)

# The executable itself: spawned as a child process (exit codes, UDP loopback runs with this test as pdrd).
pdr_add_test(plant_emulator_exe_test pdr_plant_test.cpp LIBS pdr::plant_emulator)
target_compile_definitions(plant_emulator_exe_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           PDR_PLANT_EXE="$<TARGET_FILE:pdr-plant>")
add_dependencies(plant_emulator_exe_test pdr-plant)
