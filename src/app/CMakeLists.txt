# src/app: the daemon pdrd (main, wiring, signals) and its sd_notify client.
#
# pdr::app_notify: the sd_notify(3) protocol over AF_UNIX, with no libsystemd, so the daemon and the
# tests see the same code with or without systemd. std + POSIX only.
add_library(pdr_app_notify STATIC sd_notify.cpp)
add_library(pdr::app_notify ALIAS pdr_app_notify)
target_include_directories(pdr_app_notify PUBLIC ${PROJECT_SOURCE_DIR}/src)
pdr_target_defaults(pdr_app_notify)

# pdrd: added by the daemon work
find_package(spdlog REQUIRED)
add_executable(pdrd main.cpp daemon.cpp)
target_link_libraries(pdrd PRIVATE pdr::app_notify pdr::runtime pdr::config pdr::analysis pdr::can spdlog::spdlog)
pdr_target_defaults(pdrd)
