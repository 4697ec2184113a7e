# src/app: the daemon pdrd — the RT thread (RtThread), the supervisor and its duties, the wiring
# (run_daemon) and main — and its sd_notify client.
#
# pdr::app_notify: the sd_notify(3) protocol over AF_UNIX, with no libsystemd, so the daemon and the
# tests see the same code with or without systemd. std + POSIX only.
add_library(pdr_app_notify STATIC sd_notify.cpp)
add_library(pdr::app_notify ALIAS pdr_app_notify)
target_include_directories(pdr_app_notify PUBLIC ${PROJECT_SOURCE_DIR}/src)
pdr_target_defaults(pdr_app_notify)

# pdr::app: everything of pdrd but main(), so the tests drive the supervisor's duties directly.
# nlohmann_json: the control socket's requests and replies (control_server.*; header-only, PUBLIC
# because ControlRequest carries the parsed request).
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_library(pdr_app STATIC daemon.cpp rt_thread.cpp supervisor.cpp event_log.cpp stats_json.cpp trace_writer.cpp
            control_server.cpp live_stats.cpp supervisor_control.cpp canopen_master.cpp identifier.cpp)
add_library(pdr::app ALIAS pdr_app)
target_include_directories(pdr_app PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_app PUBLIC pdr::app_notify pdr::runtime pdr::config pdr::analysis pdr::can spdlog::spdlog
                      nlohmann_json::nlohmann_json Threads::Threads)
pdr_target_defaults(pdr_app)

add_executable(pdrd main.cpp)
target_link_libraries(pdrd PRIVATE pdr::app)
pdr_target_defaults(pdrd)
