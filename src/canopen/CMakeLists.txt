# pdr::canopen: CiA 301 NMT, heartbeat, SDO (expedited) and EMCY codecs, the CiA 408 valve state
# machine, and the master's per-node boot script. Builds on pdr::can's frame vocabulary; Linux
# headers + std only: no spdlog, yaml-cpp or Eigen.
add_library(pdr_canopen nmt.cpp sdo.cpp emcy.cpp cia408.cpp node_boot.cpp boot_script.cpp)
add_library(pdr::canopen ALIAS pdr_canopen)
target_include_directories(pdr_canopen PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_canopen PUBLIC pdr::can)
pdr_target_defaults(pdr_canopen)
