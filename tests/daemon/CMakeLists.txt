# pdrd as a process, over UDP on loopback (no kernel CAN needed). Labelled threaded: in the TSan tree
# the pdrd it runs is a TSan build too (its RT thread and supervisor).
pdr_add_test(pdrd_process_test pdrd_process_test.cpp LIBS pdr::can pdr::control THREADED)
target_compile_definitions(pdrd_process_test PRIVATE PDRD_BINARY="$<TARGET_FILE:pdrd>" PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(pdrd_process_test pdrd)
