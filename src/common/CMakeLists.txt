# pdr::common: header-only vocabulary every layer may use (the number format of messages, the
# PDR_ASSERT / PDR_DEMAND tiers). std only.
add_library(pdr_common INTERFACE)
add_library(pdr::common ALIAS pdr_common)
target_include_directories(pdr_common INTERFACE ${PROJECT_SOURCE_DIR}/src)
target_compile_features(pdr_common INTERFACE cxx_std_20)
