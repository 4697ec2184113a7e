# src/app tests. sd_notify_test talks to a real AF_UNIX datagram listener (tests/support/notify_listener),
# so it needs no systemd and runs anywhere; the supervisor's duties run against a real ControlLoop over
# a FakeBus; pdrd_process_test runs pdrd as a process over UDP on loopback (no kernel CAN needed).
pdr_add_test(sd_notify_test sd_notify_test.cpp LIBS pdr::app_notify)
pdr_add_test(watchdog_gate_test watchdog_gate_test.cpp)
pdr_add_test(heartbeat_monitor_test heartbeat_monitor_test.cpp)
pdr_add_test(rt_thread_test rt_thread_test.cpp LIBS pdr::app)
pdr_add_test(supervisor_test supervisor_test.cpp LIBS pdr::app)
target_include_directories(supervisor_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)

pdr_add_test(pdrd_process_test pdrd_process_test.cpp LIBS pdr::can pdr::control)
target_compile_definitions(pdrd_process_test PRIVATE PDRD_BINARY="$<TARGET_FILE:pdrd>" PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(pdrd_process_test pdrd)

# 24 simulated hours of the supervisor's retuner path, heap use sampled hourly (label soak: a few
# minutes, in the Release stage of tools/test.sh).
pdr_add_test(supervisor_soak_test supervisor_soak_test.cpp LIBS pdr::app LABELS soak)
target_include_directories(supervisor_soak_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
