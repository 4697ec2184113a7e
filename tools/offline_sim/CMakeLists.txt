# pdr-sim: the offline simulator. The same pdr::control::Controller as the daemon, in a plain
# loop with the true plant (exact ZOH) and the scenario's disturbance; no RT threads, no sockets.
add_library(pdr_offline_sim simulation.cpp metrics.cpp report.cpp plot.cpp trace_import.cpp identify.cpp)
add_library(pdr::offline_sim ALIAS pdr_offline_sim)
target_include_directories(pdr_offline_sim PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools)
find_package(Threads REQUIRED)
target_link_libraries(pdr_offline_sim PUBLIC pdr::control pdr::analysis pdr::plant pdr::config PRIVATE Threads::Threads)
pdr_target_defaults(pdr_offline_sim)

add_executable(pdr-sim main.cpp)
target_link_libraries(pdr-sim PRIVATE pdr::offline_sim)
pdr_target_defaults(pdr-sim)

# pdr-report: runs recorded by pdrd over CAN (--trace), tabulated and plotted like pdr-sim's.
add_executable(pdr-report report_main.cpp)
target_link_libraries(pdr-report PRIVATE pdr::offline_sim)
pdr_target_defaults(pdr-report)

# pdr-identify: the model of an axis from a record of its input and output (a step, bump or relay
# experiment), for the config's model: block (docs/commissioning.md).
add_executable(pdr-identify identify_main.cpp)
target_link_libraries(pdr-identify PRIVATE pdr::offline_sim)
pdr_target_defaults(pdr-identify)
