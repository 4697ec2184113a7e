# pdr::can tests. All of these run on any Linux host: the codecs need no socket, UdpBus runs over
# loopback, FakeBus is in-process, and socketcan_bus_test only checks what needs no kernel CAN.
foreach(_t signal_codec encoder_codec valve_codec sync_codec error_frame_codec cannelloni_codec
           udp_bus fake_bus socketcan_bus)
  pdr_add_test(${_t}_test ${_t}_test.cpp LIBS pdr::can)
endforeach()

# socketcan_vcan_test needs kernel CAN, an up vcan interface (vcan0, or $PDR_VCAN_IF) and root (it runs
# `ip link` and `tc`). Policy (STYLE §6): it is always built and always registered with the label
# `vcan`, but registered DISABLED unless -DPDR_VCAN_TESTS=ON. A default `ctest` therefore lists each of
# its tests as "Not Run (Disabled)" — visibly not run, never counted as passed — instead of failing
# on hosts without CAN. In the qemu guest: configure with -DPDR_VCAN_TESTS=ON and run `ctest -L vcan`
# (or run the executable directly). Once enabled, a test that cannot open vcan FAILS; it never skips.
# It is not built through pdr_add_test only because that helper cannot pass the DISABLED property.
option(PDR_VCAN_TESTS "Enable the SocketCAN tests that need kernel CAN and vcan0 (label vcan)" OFF)
add_executable(socketcan_vcan_test socketcan_vcan_test.cpp)
target_link_libraries(socketcan_vcan_test PRIVATE pdr::can pdr_test_support GTest::gtest GTest::gtest_main)
pdr_target_defaults(socketcan_vcan_test)
if(PDR_VCAN_TESTS)
  set(_pdr_vcan_disabled FALSE)
else()
  set(_pdr_vcan_disabled TRUE)
endif()
gtest_discover_tests(socketcan_vcan_test
  PROPERTIES LABELS vcan DISABLED ${_pdr_vcan_disabled} RUN_SERIAL TRUE
  DISCOVERY_TIMEOUT 60)
