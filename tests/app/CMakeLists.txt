# src/app tests. sd_notify_test talks to a real AF_UNIX datagram listener (tests/support/notify_listener),
# so it needs no systemd and runs anywhere; the supervisor's duties run against a real ControlLoop over
# a FakeBus; pdrd_process_test runs pdrd as a process over UDP on loopback (no kernel CAN needed).
# Labelled threaded (run under TSan too) where pdr's threads run: the notifier is called from the
# supervisor thread, the watchdog gate is read across it, RtThread and the Supervisor run the RT
# thread, and in the TSan tree the pdrd that pdrd_process_test starts is a TSan build (its RT thread
# and supervisor).
pdr_add_test(sd_notify_test sd_notify_test.cpp LIBS pdr::app_notify THREADED)
pdr_add_test(watchdog_gate_test watchdog_gate_test.cpp THREADED)
pdr_add_test(heartbeat_monitor_test heartbeat_monitor_test.cpp)
pdr_add_test(live_stats_test live_stats_test.cpp LIBS pdr::app)
pdr_add_test(rt_thread_test rt_thread_test.cpp LIBS pdr::app THREADED)
pdr_add_test(supervisor_test supervisor_test.cpp LIBS pdr::app THREADED)
pdr_add_test(canopen_master_test canopen_master_test.cpp LIBS pdr::app)
pdr_add_test(canopen_emulator_test canopen_emulator_test.cpp LIBS pdr::app pdr::plant_emulator)
# control_server_test: real AF_UNIX sockets in a temporary directory, the server driven on the
# test's thread; as root, one test forks children that connect as uid 65534 (it skips otherwise).
pdr_add_test(control_server_test control_server_test.cpp LIBS pdr::app THREADED)
target_include_directories(supervisor_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
# supervisor_control_test: the control-socket duty over a real AF_UNIX socket in a temporary directory.
pdr_add_test(supervisor_control_test supervisor_control_test.cpp LIBS pdr::app THREADED)
target_include_directories(supervisor_control_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)

pdr_add_test(pdrd_process_test pdrd_process_test.cpp LIBS pdr::can pdr::control THREADED)
target_compile_definitions(pdrd_process_test PRIVATE PDRD_BINARY="$<TARGET_FILE:pdrd>" PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(pdrd_process_test pdrd)

# 24 simulated hours of the supervisor's retuner path, heap use sampled hourly (label soak: a few
# minutes, in the Release stage of tools/test.sh only; the sanitizer stages run unit and threaded).
pdr_add_test(supervisor_soak_test supervisor_soak_test.cpp LIBS pdr::app LABELS soak)
target_include_directories(supervisor_soak_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)

# identifier_test: identify through the supervisor on a real ControlLoop and the manipulator's model,
# the fit, the files, and pdr-identify's reading of them (pdr::offline_sim).
pdr_add_test(identifier_test identifier_test.cpp LIBS pdr::app pdr::offline_sim THREADED)
target_include_directories(identifier_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(identifier_test PRIVATE PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# identify_emulator_test: issue 12's accuracy table through pdrd against pdr-plant's PlantEmulator.
pdr_add_test(identify_emulator_test identify_emulator_test.cpp LIBS pdr::app pdr::plant_emulator THREADED)
target_include_directories(identify_emulator_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
