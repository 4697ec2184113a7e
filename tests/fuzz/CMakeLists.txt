# libFuzzer harnesses for every parser of outside input (docs/testing.md, "Fuzzing"), built only in
# the fuzz tree: clang++-14 with -fsanitize=fuzzer-no-link plus ASan and UBSan on all of pdr
# (tools/fuzz.sh configures it). Each harness links -fsanitize=fuzzer; its seed corpus is
# tests/fuzz/corpus/NAME (and, for the loaders, the shipped configs).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PDR_BUILD_FUZZ needs clang (tools/fuzz.sh configures clang++-14)")
endif()

function(pdr_fuzzer name source)
  cmake_parse_arguments(F "" "" "LIBS;DEFINES" ${ARGN})
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_compile_definitions(${name} PRIVATE ${F_DEFINES} PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/tools)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  list(APPEND PDR_FUZZERS ${name})
  set(PDR_FUZZERS ${PDR_FUZZERS} PARENT_SCOPE)
endfunction()

set(PDR_FUZZERS "")
pdr_fuzzer(fuzz_frames fuzz_frames.cpp LIBS pdr::can)
pdr_fuzzer(fuzz_cannelloni fuzz_cannelloni.cpp LIBS pdr::can)
pdr_fuzzer(fuzz_canopen fuzz_canopen.cpp LIBS pdr::canopen)
pdr_fuzzer(fuzz_daemon_config fuzz_config.cpp LIBS pdr::config DEFINES PDR_FUZZ_LOADER=0)
pdr_fuzzer(fuzz_plant_config fuzz_config.cpp LIBS pdr::config DEFINES PDR_FUZZ_LOADER=1)
pdr_fuzzer(fuzz_scenario fuzz_config.cpp LIBS pdr::config DEFINES PDR_FUZZ_LOADER=2)
pdr_fuzzer(fuzz_record_csv fuzz_record_csv.cpp LIBS pdr::offline_sim)
pdr_fuzzer(fuzz_control fuzz_control.cpp LIBS pdr::app)
add_custom_target(fuzzers DEPENDS ${PDR_FUZZERS})
