# pdr::plant: what acts on the simulated or emulated plant besides the controller (no I/O).
add_library(pdr_plant disturbance.cpp)
add_library(pdr::plant ALIAS pdr_plant)
target_include_directories(pdr_plant PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_plant PUBLIC pdr::control)
pdr_target_defaults(pdr_plant)
