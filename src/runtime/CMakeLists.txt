# pdr::runtime: the daemon's real-time layer: queues, mailbox, cycle clock, histogram, faults,
# rt_setup, telemetry records and the control loop. No spdlog here: nothing in runtime logs;
# the supervisor in src/app formats the telemetry.
find_package(Threads REQUIRED)
add_library(pdr_runtime cycle_clock.cpp rt_setup.cpp control_loop.cpp canopen_link.cpp)
add_library(pdr::runtime ALIAS pdr_runtime)
target_include_directories(pdr_runtime PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_runtime PUBLIC pdr::control pdr::can pdr::canopen Threads::Threads)
pdr_target_defaults(pdr_runtime)
