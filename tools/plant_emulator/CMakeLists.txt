# pdr-plant: the manipulator's rotation axis (valve, plant, encoder) emulated on a CAN bus for pdrd.
# The library is the emulator as a class, stepped by its caller (no threads, no clock), so tests and
# benches run it in-process on a FakeBus, and its CSV sink (which writes from a thread of its own);
# the executable adds the realtime/sync loops and signals.
add_library(pdr_plant_emulator plant_emulator.cpp sample_csv.cpp canopen_slave.cpp canopen_profiles.cpp fault_command.cpp)
add_library(pdr::plant_emulator ALIAS pdr_plant_emulator)
target_include_directories(pdr_plant_emulator PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(pdr_plant_emulator PUBLIC pdr::control pdr::plant pdr::can pdr::canopen pdr::config)
pdr_target_defaults(pdr_plant_emulator)

add_executable(pdr-plant main.cpp)
target_link_libraries(pdr-plant PRIVATE pdr::plant_emulator pdr::runtime)
pdr_target_defaults(pdr-plant)
