# The include layering of docs/architecture.md over src/ and tools/ (label unit), and its self-test:
# stray includes injected into a copy of the tree must each be refused with their violation.
find_program(BASH_PROGRAM bash REQUIRED)
add_test(NAME layering.includes COMMAND ${BASH_PROGRAM} ${PROJECT_SOURCE_DIR}/tools/check_layering.sh ${PROJECT_SOURCE_DIR})
add_test(NAME layering.includes_is_enforced COMMAND ${BASH_PROGRAM} ${CMAKE_CURRENT_SOURCE_DIR}/selftest.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layering.includes layering.includes_is_enforced PROPERTIES LABELS unit FAIL_REGULAR_EXPRESSION "FAIL:")
