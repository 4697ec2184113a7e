# src/app tests. sd_notify_test talks to a real AF_UNIX datagram listener (tests/support/notify_listener),
# so it needs no systemd and runs anywhere.
pdr_add_test(sd_notify_test sd_notify_test.cpp LIBS pdr::app_notify)
pdr_add_test(watchdog_gate_test watchdog_gate_test.cpp)
