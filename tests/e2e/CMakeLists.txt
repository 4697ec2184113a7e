# End-to-end over vcan (label vcan): pdr-plant + pdrd, natively or in the qemu guest of
# tools/vcan/run.sh. A few minutes: two 90 s runs in parallel, then tau_s: auto next to the fault script.
set(PDR_E2E_DURATION_S 90 CACHE STRING "seconds per controller in the vcan end-to-end test")
set(PDR_E2E_RATE_HZ 250 CACHE STRING "loop rate of the vcan end-to-end test")
add_test(NAME e2e.vcan_manipulator
         COMMAND ${PROJECT_SOURCE_DIR}/tests/e2e/check_e2e.sh ${PROJECT_BINARY_DIR} ${PDR_E2E_DURATION_S} ${PDR_E2E_RATE_HZ})
set_tests_properties(e2e.vcan_manipulator PROPERTIES LABELS vcan TIMEOUT 1500 RESOURCE_LOCK vcan0
                     FAIL_REGULAR_EXPRESSION "FAIL:")
