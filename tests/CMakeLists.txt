include(GoogleTest)

# Test-only support: the allocation counter (replaces global operator new/delete) and the
# sd_notify listener (the service manager's end of NOTIFY_SOCKET).
add_library(pdr_test_support STATIC support/alloc_counter.cpp support/notify_listener.cpp support/child_process.cpp
  support/bounded_cases.cpp)
target_include_directories(pdr_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
pdr_target_defaults(pdr_test_support)

# Labels (what runs where: docs/testing.md). One label per test (gtest_discover_tests of CMake 3.25
# cannot give a test several). tools/test.sh runs every test in the Release tree, the labels unit and
# threaded under ASan+UBSan and the label threaded under TSan:
#   unit      in-process tests and tests of the programs as processes; no kernel CAN, no systemd
#   threaded  the same kind, and they run threads of pdr's (runtime, FakeBus, the daemon, tests/app,
#             FFT plans from several threads, pdr-sim's thread pool and certificate thread):
#             pdr_add_test(... THREADED)
#   soak      long in-process runs (24 simulated hours of the supervisor, the decade scan of every
#             numeric config key): Release only
#   vcan      through the vcan harness (qemu guest here): Release only
#   systemd   the unit file, sysusers entry and install layout: Release only
# The labels unit and threaded each have a build target, tests_<label>, with every test executable
# of that label and the programs the tests run by path (pdrd, pdr-plant, pdr-sim, pdr-report): the
# sanitizer trees build only those (`cmake --build build-tsan --target tests_threaded`).
set(PDR_TEST_PROGRAMS pdrd pdr-plant pdr-sim pdr-report)

# pdr_add_test(NAME source... LIBS lib... [LABELS label] [THREADED]): one GoogleTest executable,
# discovered by ctest; label `unit` unless LABELS or THREADED (label `threaded`) says otherwise.
function(pdr_add_test name)
  cmake_parse_arguments(T "THREADED" "LABELS" "LIBS" ${ARGN})
  add_executable(${name} ${T_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${T_LIBS} pdr_test_support GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  pdr_target_defaults(${name})
  if(T_THREADED AND T_LABELS)
    message(FATAL_ERROR "pdr_add_test(${name}): THREADED is the label threaded; give LABELS or THREADED")
  elseif(T_THREADED)
    set(_label threaded)
  elseif(T_LABELS)
    set(_label ${T_LABELS})
  else()
    set(_label unit)
  endif()
  pdr_label_targets(${_label} ${name})
  gtest_discover_tests(${name} PROPERTIES LABELS ${_label} DISCOVERY_TIMEOUT 60)
endfunction()

# pdr_label_targets(LABEL target...): targets a test of that label needs built (for tests added
# with add_test rather than pdr_add_test).
function(pdr_label_targets label)
  set_property(GLOBAL APPEND PROPERTY PDR_TEST_TARGETS_${label} ${ARGN})
endfunction()

# One folder per folder of src/ and tools/ (tests/<module>/<file>_test.cpp), plus the end-to-end,
# systemd and layering checks.
add_subdirectory(common)
add_subdirectory(control)
add_subdirectory(analysis)
add_subdirectory(plant)
add_subdirectory(can)
add_subdirectory(canopen)
add_subdirectory(runtime)
add_subdirectory(config)
add_subdirectory(app)
if(PDR_BUILD_TOOLS)
  add_subdirectory(offline_sim)
  add_subdirectory(plant_emulator)
  add_subdirectory(pdrctl)
  add_subdirectory(e2e)
endif()
add_subdirectory(systemd)
add_subdirectory(layering)
if(NOT PDR_BUILD_FUZZ)  # the fuzz harnesses replayed over their corpora (libFuzzer: the top level adds it)
  add_subdirectory(fuzz)
endif()
# The test support's own check: run_bounded() reports what the bad-config tests rely on it to.
pdr_add_test(bounded_cases_test support/bounded_cases_test.cpp)

# tests_<label>: the test executables of each label, and the programs tests run by path.
foreach(_label unit threaded)
  add_custom_target(tests_${_label})
  get_property(_targets GLOBAL PROPERTY PDR_TEST_TARGETS_${_label})
  foreach(_target ${_targets} ${PDR_TEST_PROGRAMS})
    if(TARGET ${_target})
      add_dependencies(tests_${_label} ${_target})
    endif()
  endforeach()
endforeach()
