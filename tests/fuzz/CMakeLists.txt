# libFuzzer harnesses for every parser of outside input (docs/testing.md, "Fuzzing"), built only in
# the fuzz tree: clang++-14 with -fsanitize=fuzzer-no-link plus ASan and UBSan on all of pdr
# (tools/fuzz.sh configures it). Each harness links -fsanitize=fuzzer; its seed corpus is
# tests/fuzz/corpus/NAME (and, for the loaders, the shipped configs). A crash's input goes into
# tests/fuzz/regressions/NAME/ with the fix: replayed by the ordinary suites (below).
# Without PDR_BUILD_FUZZ (the ordinary test trees, GCC): each harness linked with replay_main.cpp
# instead of libFuzzer, as the unit test fuzz.replay.NAME over its seed corpus and
# tests/fuzz/regressions/NAME (every input that once crashed it).
set(_pdr_fuzz_harnesses
  "fuzz_frames|fuzz_frames.cpp|pdr::can|"
  "fuzz_cannelloni|fuzz_cannelloni.cpp|pdr::can|"
  "fuzz_canopen|fuzz_canopen.cpp|pdr::canopen|"
  "fuzz_daemon_config|fuzz_config.cpp|pdr::config|PDR_FUZZ_LOADER=0"
  "fuzz_plant_config|fuzz_config.cpp|pdr::config|PDR_FUZZ_LOADER=1"
  "fuzz_scenario|fuzz_config.cpp|pdr::config|PDR_FUZZ_LOADER=2"
  "fuzz_record_csv|fuzz_record_csv.cpp|pdr::offline_sim|"
  "fuzz_control|fuzz_control.cpp|pdr::app|")
if(NOT PDR_BUILD_FUZZ)
  foreach(_h ${_pdr_fuzz_harnesses})
    string(REPLACE "|" ";" _f "${_h}")
    list(GET _f 0 _name)
    list(GET _f 1 _src)
    list(GET _f 2 _lib)
    list(GET _f 3 _def)
    if(NOT TARGET ${_lib})
      continue()  # pdr::offline_sim without PDR_BUILD_TOOLS
    endif()
    add_executable(replay_${_name} ${_src} replay_main.cpp)
    target_link_libraries(replay_${_name} PRIVATE ${_lib})
    target_compile_definitions(replay_${_name} PRIVATE ${_def} PDR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_include_directories(replay_${_name} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/tools)
    pdr_target_defaults(replay_${_name})
    pdr_label_targets(unit replay_${_name})
    add_test(NAME fuzz.replay.${_name}
             COMMAND replay_${_name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${_name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${_name})
    set_tests_properties(fuzz.replay.${_name} PROPERTIES LABELS unit TIMEOUT 300)
  endforeach()
  return()
endif()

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
