include(GoogleTest)

# Test-only support: the allocation counter (replaces global operator new/delete) and the
# sd_notify listener (the service manager's end of NOTIFY_SOCKET).
add_library(pdr_test_support STATIC support/alloc_counter.cpp support/notify_listener.cpp support/child_process.cpp)
target_include_directories(pdr_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
pdr_target_defaults(pdr_test_support)

# pdr_add_test(NAME source... LIBS lib...): one GoogleTest executable, discovered by ctest.
function(pdr_add_test name)
  cmake_parse_arguments(T "" "" "LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${T_LIBS} pdr_test_support GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  pdr_target_defaults(${name})
  set(_labels ${T_LABELS})
  if(NOT _labels)
    set(_labels unit)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${_labels}" DISCOVERY_TIMEOUT 60)
endfunction()

# One folder per folder of src/ and tools/ (tests/<module>/<file>_test.cpp), plus the end-to-end,
# systemd and layering checks.
add_subdirectory(common)
add_subdirectory(control)
add_subdirectory(analysis)
add_subdirectory(plant)
add_subdirectory(can)
add_subdirectory(runtime)
add_subdirectory(config)
add_subdirectory(app)
if(PDR_BUILD_TOOLS)
  add_subdirectory(offline_sim)
  add_subdirectory(plant_emulator)
  add_subdirectory(e2e)
endif()
add_subdirectory(systemd)
add_subdirectory(layering)
