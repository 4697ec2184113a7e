include(GoogleTest)

# Test-only support: the allocation counter (replaces global operator new/delete).
add_library(pdr_test_support STATIC support/alloc_counter.cpp)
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

add_subdirectory(control)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim/CMakeLists.txt AND TARGET pdr_offline_sim)
  add_subdirectory(sim)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/config/CMakeLists.txt AND TARGET pdr_config)
  add_subdirectory(config)
endif()
