# End-to-end over vcan (label vcan): pdr-plant + pdrd, natively or in the qemu guest of
# tools/vcan/run.sh. About 240 s of guest time: two 90 s runs in parallel, then tau_s: auto, the fault
# script and the candump rate run, one after the other; in the qemu guest that is 5-10 min of wall time, more on a
# loaded host (docs/vcan_harness.md).
set(PDR_E2E_DURATION_S 90 CACHE STRING "seconds per controller in the vcan end-to-end test")
set(PDR_E2E_RATE_HZ 250 CACHE STRING "loop rate of the vcan end-to-end test")
add_test(NAME e2e.vcan_manipulator
         COMMAND ${PROJECT_SOURCE_DIR}/tests/e2e/check_e2e.sh ${PROJECT_BINARY_DIR} ${PDR_E2E_DURATION_S} ${PDR_E2E_RATE_HZ})
# TIMEOUT is only a backstop (CI's whole budget): the harness bounds a hang itself, in guest time
# (--timeout-s) and by the guest's heartbeat, so a slow, loaded host makes the test longer, not failed.
set_tests_properties(e2e.vcan_manipulator PROPERTIES LABELS vcan TIMEOUT 5400 RESOURCE_LOCK vcan0
                     FAIL_REGULAR_EXPRESSION "FAIL:")

# CANopen end to end (issue 11): pdrd as the master of pdr-plant's CiA 406/408 nodes on vcan0, with
# fault injection (tools/e2e/canopen.sh), judged from candump's log (tests/e2e/check_canopen.sh).
add_test(NAME e2e.vcan_canopen COMMAND ${PROJECT_SOURCE_DIR}/tests/e2e/check_canopen.sh ${PROJECT_BINARY_DIR} 250)
set_tests_properties(e2e.vcan_canopen PROPERTIES LABELS vcan TIMEOUT 3600 RESOURCE_LOCK vcan0
                     FAIL_REGULAR_EXPRESSION "FAIL:")
# Commissioning end to end (issue 12): identify the emulated axis through pdrd, check the config
# with the model, run the proposed controller with it beside the true model (tools/e2e/commission.sh),
# judged by tests/e2e/check_commission.sh. About 2.5 min of wall time in the qemu guest.
add_test(NAME e2e.vcan_commission
         COMMAND ${PROJECT_SOURCE_DIR}/tests/e2e/check_commission.sh ${PROJECT_BINARY_DIR} ${PDR_E2E_RATE_HZ} ${PDR_E2E_DURATION_S})
set_tests_properties(e2e.vcan_commission PROPERTIES LABELS vcan TIMEOUT 3600 RESOURCE_LOCK "vcan0;vcan1"
                     FAIL_REGULAR_EXPRESSION "FAIL:")
