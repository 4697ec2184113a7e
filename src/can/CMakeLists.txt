# pdr::can: pure CAN codecs, the Bus interface and its transports (SocketCAN, cannelloni UDP, fake).
# Linux headers + std only: no spdlog, yaml-cpp or Eigen.
add_library(pdr_can
  signal_codec.cpp encoder_codec.cpp valve_codec.cpp setpoint_codec.cpp sync_codec.cpp error_frame_codec.cpp
  cannelloni_codec.cpp bus.cpp bus_settings.cpp bus_load.cpp detail/rx_message.cpp socketcan_bus.cpp udp_bus.cpp fake_bus.cpp)
add_library(pdr::can ALIAS pdr_can)
target_include_directories(pdr_can PUBLIC ${PROJECT_SOURCE_DIR}/src)
pdr_target_defaults(pdr_can)
