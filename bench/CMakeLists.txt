# Google Benchmark programs: they print figures; they are not part of pass/fail.
add_executable(controller_bench controller_bench.cpp)
target_link_libraries(controller_bench PRIVATE pdr::control benchmark::benchmark benchmark::benchmark_main)
pdr_target_defaults(controller_bench)

if(TARGET pdr_offline_sim)
  add_executable(sim_bench sim_bench.cpp)
  target_link_libraries(sim_bench PRIVATE pdr_offline_sim benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(sim_bench PRIVATE PDR_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/config/scenarios")
  pdr_target_defaults(sim_bench)
endif()

if(TARGET pdr_offline_sim)
  add_executable(analysis_bench analysis_bench.cpp)
  target_link_libraries(analysis_bench PRIVATE pdr_offline_sim benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(analysis_bench PRIVATE PDR_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/config/scenarios")
  pdr_target_defaults(analysis_bench)
endif()

# The RT loop over a long run next to cyclictest (issue 4, item 6). Plain program: it prints figures.
add_executable(loop_bench loop_bench.cpp)
target_include_directories(loop_bench PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(loop_bench PRIVATE pdr::runtime pdr::can pdr::control)
pdr_target_defaults(loop_bench)
# Its --json is JSON (a figure it did not measure, e.g. cyclictest's with --no-cyclictest, is null;
# it wrote a bare nan). Two seconds without cyclictest; not a latency check.
if(PDR_BUILD_TESTS)
  add_test(NAME bench.loop_bench_json
           COMMAND sh -c "$<TARGET_FILE:loop_bench> --duration-s 2 --priority 1 --no-cyclictest --json loop_bench_test.json >/dev/null && /usr/bin/python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); sys.exit(0 if j[\"cyclictest\"][\"p50_us\"] is None and j[\"loop\"][\"p50_us\"] > 0 else 1)' loop_bench_test.json"
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # SCHED_FIFO 1 (the lowest), alone: a real-time thread pinned beside timing-sensitive tests is not wanted.
  set_tests_properties(bench.loop_bench_json PROPERTIES LABELS unit TIMEOUT 60 RUN_SERIAL TRUE)
endif()
