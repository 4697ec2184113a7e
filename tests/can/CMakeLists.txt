# pdr::can tests. All of these run on any Linux host: the codecs need no socket, UdpBus runs over
# loopback, FakeBus is in-process, and socketcan_bus_test only checks what needs no kernel CAN.
foreach(_t signal_codec encoder_codec valve_codec setpoint_codec sync_codec error_frame_codec cannelloni_codec
           udp_bus socketcan_bus bus_load)
  pdr_add_test(${_t}_test ${_t}_test.cpp LIBS pdr::can)
endforeach()
# FakeBus: set_link()/service() from a supervisor thread while the RT thread cycles (TSan too).
pdr_add_test(fake_bus_test fake_bus_test.cpp LIBS pdr::can THREADED)

# socketcan_vcan_test needs kernel CAN, an up vcan interface (vcan0, or $PDR_VCAN_IF) and root (it runs
# `ip link` and `tc`). ctest runs it through the vcan harness (tools/vcan/run.sh, docs/vcan_harness.md):
# natively where the host kernel has vcan, else in a qemu guest booting Debian's kernel. It is one ctest
# test, `vcan.socketcan_bus` (label `vcan`); the gtest cases are listed in its output. When the harness
# cannot run (no qemu, no kernel package, timeout) the harness exits 125 and the test FAILS: it is never
# skipped. Direct run on a host with vcan0: `sudo build/tests/can/socketcan_vcan_test`.
# RESOURCE_LOCK vcan0: natively, the tests take vcan0 down and delete it; every other ctest test that
# uses the harness must take the same lock.
set(PDR_VCAN_MODE "auto" CACHE STRING "How ctest runs the vcan tests: auto, native or qemu (tools/vcan/run.sh --mode)")
set_property(CACHE PDR_VCAN_MODE PROPERTY STRINGS auto native qemu)
add_executable(socketcan_vcan_test socketcan_vcan_test.cpp)
target_link_libraries(socketcan_vcan_test PRIVATE pdr::can pdr_test_support GTest::gtest GTest::gtest_main)
pdr_target_defaults(socketcan_vcan_test)
add_test(NAME vcan.socketcan_bus
  COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan/run.sh --mode ${PDR_VCAN_MODE} --ifaces vcan0
          --writable ${CMAKE_BINARY_DIR} --timeout-s 600
          -- $<TARGET_FILE:socketcan_vcan_test>
             --gtest_output=xml:${CMAKE_CURRENT_BINARY_DIR}/socketcan_vcan_test.xml)
# The harness checks itself once per suite: status, stdout/stderr, arguments, environment, cwd, shares.
add_test(NAME vcan.harness
  COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan/selftest.sh --mode ${PDR_VCAN_MODE} ${CMAKE_CURRENT_BINARY_DIR})
# TIMEOUT is a backstop for a first run that fetches the kernel package and builds the initramfs on a
# loaded host; the harness bounds a hang itself (--timeout-s in guest time, the guest's heartbeat).
set_tests_properties(vcan.socketcan_bus vcan.harness PROPERTIES
  LABELS vcan TIMEOUT 3600 RESOURCE_LOCK vcan0)
