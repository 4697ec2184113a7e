# Checks of the systemd unit, the sysusers entry and the install layout (label systemd: they check
# files and the install rules, not pdr's code, so they run in the Release tree only). They run
# offline, with no systemd as PID 1, but need systemd-analyze and systemd-sysusers from the Debian
# package systemd (tools/install-deps.sh installs it); without them they fail and say so.
# Each check prints a "FAIL: ..." line when it fails; the *_is_enforced tests run a check on a
# deliberately bad input and pass only if it reports exactly that failure, so a check that stopped
# working (a parse that finds nothing, a comparison that is never true) cannot pass unnoticed.
find_program(BASH_PROGRAM bash REQUIRED)
set(_layout ${PROJECT_BINARY_DIR}/systemd/install_layout.env)
set(_check_unit ${CMAKE_CURRENT_SOURCE_DIR}/check_unit.sh)
set(_check_install ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh)

# (a) systemd-analyze verify: no error and no warning about the unit.
add_test(NAME systemd_unit_verify COMMAND ${BASH_PROGRAM} ${_check_unit} verify ${_layout})
add_test(NAME systemd_unit_verify_is_enforced
         COMMAND ${BASH_PROGRAM} ${_check_unit} verify ${_layout} "NoSuchSetting=yes")
set_tests_properties(systemd_unit_verify_is_enforced PROPERTIES
  PASS_REGULAR_EXPRESSION "FAIL: systemd-analyze verify warns about the unit")

# (b) systemd-analyze security --offline: exposure <= 2.0.
add_test(NAME systemd_unit_security COMMAND ${BASH_PROGRAM} ${_check_unit} security ${_layout} 2.0)
set_tests_properties(systemd_unit_security PROPERTIES PASS_REGULAR_EXPRESSION "PASS: exposure [0-9.]+ <= 2.0"
  FAIL_REGULAR_EXPRESSION "FAIL:")
add_test(NAME systemd_unit_security_is_enforced COMMAND ${BASH_PROGRAM} ${_check_unit} security ${_layout} 0.5)
set_tests_properties(systemd_unit_security_is_enforced PROPERTIES
  PASS_REGULAR_EXPRESSION "FAIL: exposure [0-9.]+ is above 0.5")
# The comparison itself, at the boundary, with a stand-in reporting a given exposure.
foreach(_case "2.0;PASS: exposure 2.0 <= 2.0" "2.1;FAIL: exposure 2.1 is above 2.0")
  list(GET _case 0 _exposure)
  list(GET _case 1 _expect)
  string(REPLACE "." "_" _name ${_exposure})
  add_test(NAME systemd_unit_security_exposure_${_name}_against_2_0
           COMMAND ${BASH_PROGRAM} ${_check_unit} security ${_layout} 2.0)
  set_tests_properties(systemd_unit_security_exposure_${_name}_against_2_0 PROPERTIES
    ENVIRONMENT "PDR_SYSTEMD_ANALYZE=${CMAKE_CURRENT_SOURCE_DIR}/fake_systemd_analyze.sh;PDR_FAKE_EXPOSURE=${_exposure}"
    PASS_REGULAR_EXPRESSION "${_expect}" LABELS systemd TIMEOUT 120)
endforeach()

# (c) cmake --install into a temporary DESTDIR, prefixes /usr and /opt/pdr.
add_test(NAME systemd_install_layout
         COMMAND ${BASH_PROGRAM} ${_check_install} layout ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${_layout}
                 ${PROJECT_SOURCE_DIR})
# (d) systemd-sysusers creates the user pdr (into a temporary root).
add_test(NAME systemd_sysusers COMMAND ${BASH_PROGRAM} ${_check_install} sysusers ${PROJECT_SOURCE_DIR})

set_tests_properties(systemd_unit_verify systemd_unit_verify_is_enforced systemd_unit_security
  systemd_unit_security_is_enforced systemd_install_layout systemd_sysusers PROPERTIES LABELS systemd TIMEOUT 120)
