# src/app tests. sd_notify_test talks to a real AF_UNIX datagram listener (tests/support/notify_listener),
# so it needs no systemd and runs anywhere.
# Both labelled threaded (run under TSan too): the notifier is called from the supervisor thread.
pdr_add_test(sd_notify_test sd_notify_test.cpp LIBS pdr::app_notify THREADED)
pdr_add_test(watchdog_gate_test watchdog_gate_test.cpp THREADED)
