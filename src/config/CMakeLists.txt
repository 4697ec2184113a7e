# pdr::config: YAML -> validated plain structs. The only code that includes yaml-cpp.
add_library(pdr_config config_error.cpp scenario.cpp scenario_loader.cpp daemon_config.cpp plant_config.cpp detail/yaml_reader.cpp
  detail/sections.cpp detail/canopen_section.cpp)
add_library(pdr::config ALIAS pdr_config)
target_include_directories(pdr_config PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_config PUBLIC pdr::control pdr::analysis pdr::plant pdr::can pdr::canopen pdr::runtime PRIVATE yaml-cpp)
pdr_target_defaults(pdr_config)
