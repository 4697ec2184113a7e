# tools/pdrctl: the control-socket client. format_test and watch_test (unit): the output functions
# in-process (the ASCII plot, the Prometheus text, the CSV rows, the status summary, the watch
# frame). The others run a daemon's socket on a thread of the test (label threaded): client_test
# and pdrctl_test against a fake daemon (fake_pdrd.hpp: canned replies, records, garbage, silence);
# pdrctl_test runs pdrctl as a process (exit statuses; as root, one case connects as uid 65534 and
# skips otherwise; watch on a pseudo-terminal); trace_compat_test runs pdrd's own ControlServer and
# TraceWriter and requires `pdrctl record` to write the trace byte for byte.
pdr_add_test(pdrctl_format_test format_test.cpp LIBS pdr::pdrctl)
pdr_add_test(pdrctl_watch_test watch_test.cpp LIBS pdr::pdrctl)
pdr_add_test(pdrctl_client_test client_test.cpp LIBS pdr::pdrctl THREADED)
pdr_add_test(pdrctl_test pdrctl_test.cpp LIBS pdr::pdrctl THREADED)
target_compile_definitions(pdrctl_test PRIVATE PDRCTL_EXE="$<TARGET_FILE:pdrctl>")
add_dependencies(pdrctl_test pdrctl)
pdr_add_test(pdrctl_trace_compat_test trace_compat_test.cpp LIBS pdr::pdrctl pdr::app THREADED)
target_compile_definitions(pdrctl_trace_compat_test PRIVATE PDRCTL_EXE="$<TARGET_FILE:pdrctl>")
add_dependencies(pdrctl_trace_compat_test pdrctl)
pdr_label_targets(threaded pdrctl)

# The bash completion, sourced into a plain bash.
find_program(BASH_PROGRAM bash REQUIRED)
add_test(NAME pdrctl.bash_completion
         COMMAND ${BASH_PROGRAM} ${CMAKE_CURRENT_SOURCE_DIR}/completion_test.sh
                 ${PROJECT_SOURCE_DIR}/tools/pdrctl/pdrctl.bash-completion)
set_tests_properties(pdrctl.bash_completion PROPERTIES LABELS unit FAIL_REGULAR_EXPRESSION "FAIL:")

# pdrd + pdr-plant over UDP on loopback, driven by pdrctl (set-reference, record, disable, enable)
# and `pdrctl watch` read back from a tmux pane (label threaded: pdrd's threads, the sanitizer trees'
# pdrd; tools/install-deps.sh installs tmux and python3).
add_test(NAME pdrctl.e2e_udp
         COMMAND ${BASH_PROGRAM} ${CMAKE_CURRENT_SOURCE_DIR}/e2e_udp_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(pdrctl.e2e_udp PROPERTIES LABELS threaded TIMEOUT 180 FAIL_REGULAR_EXPRESSION "FAIL:")
