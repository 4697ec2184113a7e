# pdr::config: YAML -> validated plain structs. The only code that includes yaml-cpp.
add_library(pdr_config config_error.cpp scenario.cpp scenario_loader.cpp detail/yaml_reader.cpp detail/sections.cpp)
add_library(pdr::config ALIAS pdr_config)
target_include_directories(pdr_config PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pdr_config PUBLIC pdr::control pdr::plant pdr::can PRIVATE yaml-cpp)
pdr_target_defaults(pdr_config)
