# pdrctl: the command-line client of pdrd's control socket (status, commands, watch, record, metrics).
# pdr::pdrctl is everything but main(): the client (connect, requests, replies and records against a
# deadline), the output formats (status text, Prometheus text, pdrd --trace's CSV rows, the ASCII
# plot) and the terminal view, so tests/pdrctl drives them directly. Layering: common only, and
# std + POSIX + nlohmann-json (tools/check_layering.sh).
find_package(nlohmann_json 3 REQUIRED)
add_library(pdr_pdrctl STATIC client.cpp format.cpp watch.cpp)
add_library(pdr::pdrctl ALIAS pdr_pdrctl)
target_include_directories(pdr_pdrctl PUBLIC ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(pdr_pdrctl PUBLIC pdr::common nlohmann_json::nlohmann_json)
pdr_target_defaults(pdr_pdrctl)

add_executable(pdrctl main.cpp)
target_link_libraries(pdrctl PRIVATE pdr::pdrctl)
target_compile_definitions(pdrctl PRIVATE PDRCTL_VERSION="${PROJECT_VERSION}")
pdr_target_defaults(pdrctl)
