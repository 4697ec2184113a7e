# pdr::runtime: the real-time primitives of the daemon (queues, mailbox, cycle clock, histogram, faults).
# std + POSIX only for now; spdlog joins when the logger thread lands (STYLE §1).
find_package(Threads REQUIRED)
add_library(pdr_runtime cycle_clock.cpp)
add_library(pdr::runtime ALIAS pdr_runtime)
target_include_directories(pdr_runtime PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_runtime PUBLIC Threads::Threads)
pdr_target_defaults(pdr_runtime)
