# Install layout (GNUInstallDirs). Included at the end of the top-level CMakeLists.txt, after every
# target exists. With the Debian prefix, `cmake --install build --prefix /usr` lays out:
#
#   /usr/bin/pdrd, pdr-plant, pdr-sim, pdr-identify, pdrctl   the programs that were built
#   /usr/share/bash-completion/completions/pdrctl   pdrctl's bash completion
#   ${PDR_SYSTEMD_UNIT_DIR}/pdrd.service        /lib/systemd/system on Debian 12 (pkg-config systemd)
#   /usr/lib/sysusers.d/pdr.conf                the user pdr (PDR_SYSUSERS_DIR)
#   /etc/pdr/pdrd.yaml                          the default config (not overwritten if present)
#   /usr/share/doc/pdr/                         README, docs/*.md, examples/ (config/: pdrd.yaml,
#                                               examples/*.yaml, scenarios/, plant/)
#
# The unit and the config directory follow the prefix in effect at install time (--prefix or
# CMAKE_INSTALL_PREFIX): both are resolved by an install(CODE) rule, so ExecStart= always names the
# installed binary and config. Relative PDR_*_DIR values are relative to that prefix too.
include(GNUInstallDirs)
include(${CMAKE_CURRENT_LIST_DIR}/pdr_systemd_unit.cmake)

# systemd's system unit directory: systemd.pc's systemdsystemunitdir (/lib/systemd/system on
# Debian 12, independent of the prefix: it is where PID 1 looks), else <prefix>/lib/systemd/system.
if(NOT DEFINED PDR_SYSTEMD_UNIT_DIR)
  set(_pdr_unit_dir "lib/systemd/system")
  find_package(PkgConfig QUIET)
  if(PKG_CONFIG_FOUND)
    pkg_get_variable(_pdr_pc_unit_dir systemd systemdsystemunitdir)
    if(_pdr_pc_unit_dir)
      set(_pdr_unit_dir "${_pdr_pc_unit_dir}")
    endif()
  endif()
  set(PDR_SYSTEMD_UNIT_DIR "${_pdr_unit_dir}" CACHE STRING
      "systemd system unit directory (relative: under the install prefix)")
endif()
# Always <prefix>/lib/sysusers.d (not LIBDIR: on Debian that is lib/<multiarch>).
set(PDR_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d directory (relative: under the install prefix)")

# Programs. pdrd and pdr-plant are built by other parts of the tree and may not exist yet.
set(_pdr_programs "")
foreach(_pdr_program pdrd pdr-plant pdr-sim pdr-identify pdrctl)
  if(TARGET ${_pdr_program})
    install(TARGETS ${_pdr_program} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    list(APPEND _pdr_programs ${_pdr_program})
  endif()
endforeach()
list(JOIN _pdr_programs " " _pdr_programs)
# pdrctl's bash completion, where bash-completion looks for it by the command's name.
if(TARGET pdrctl)
  install(FILES ${PROJECT_SOURCE_DIR}/tools/pdrctl/pdrctl.bash-completion
          DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME pdrctl)
endif()

# The unit, for the configured prefix, in the build tree (tests/systemd analyses this copy).
set(PDR_UNIT_TEMPLATE ${PROJECT_SOURCE_DIR}/systemd/pdrd.service.in)
set(PDR_BUILD_UNIT ${PROJECT_BINARY_DIR}/systemd/pdrd.service)
pdr_generate_unit(${PDR_UNIT_TEMPLATE} ${PDR_BUILD_UNIT} "${CMAKE_INSTALL_PREFIX}")

# The unit, for the install-time prefix: generated just before the install(FILES) that installs it.
set(_pdr_install_unit ${PROJECT_BINARY_DIR}/systemd/install/pdrd.service)
set(_pdr_default_config ${PROJECT_SOURCE_DIR}/config/pdrd.yaml)
install(CODE "
  set(CMAKE_INSTALL_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(CMAKE_INSTALL_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(CMAKE_INSTALL_DOCDIR \"${CMAKE_INSTALL_DOCDIR}\")
  set(CMAKE_INSTALL_LIBDIR \"${CMAKE_INSTALL_LIBDIR}\")
  include(\"${CMAKE_CURRENT_LIST_DIR}/pdr_systemd_unit.cmake\")
  pdr_generate_unit(\"${PDR_UNIT_TEMPLATE}\" \"${_pdr_install_unit}\" \"\${CMAKE_INSTALL_PREFIX}\")
")
install(FILES ${_pdr_install_unit} DESTINATION ${PDR_SYSTEMD_UNIT_DIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/pdr.sysusers DESTINATION ${PDR_SYSUSERS_DIR} RENAME pdr.conf)

# The default config, to <sysconfdir>/pdr for the install-time prefix (/etc/pdr for /usr). Checked
# at install time, since config/pdrd.yaml is written elsewhere in the tree; an existing file there
# is the site's config and is left alone.
install(CODE "
  set(CMAKE_INSTALL_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(CMAKE_INSTALL_LIBDIR \"${CMAKE_INSTALL_LIBDIR}\")
  include(\"${CMAKE_CURRENT_LIST_DIR}/pdr_systemd_unit.cmake\")
  if(EXISTS \"${_pdr_default_config}\")
    pdr_full_sysconfdir(_pdr_etc \"\${CMAKE_INSTALL_PREFIX}\")
    if(EXISTS \"\$ENV{DESTDIR}\${_pdr_etc}/pdr/pdrd.yaml\")
      message(STATUS \"Keeping: \$ENV{DESTDIR}\${_pdr_etc}/pdr/pdrd.yaml (the default is in the docs' examples/)\")
    else()
      file(INSTALL DESTINATION \"\${_pdr_etc}/pdr\" TYPE FILE FILES \"${_pdr_default_config}\")
    endif()
  endif()
")

# Documentation and examples.
file(GLOB _pdr_docs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${_pdr_docs} DESTINATION ${CMAKE_INSTALL_DOCDIR})
# examples/scenarios (pdr-sim), examples/plant (pdr-plant), examples/*.yaml (pdrd variants).
foreach(_pdr_dir scenarios plant)
  if(IS_DIRECTORY ${PROJECT_SOURCE_DIR}/config/${_pdr_dir})
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/${_pdr_dir} DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples
            FILES_MATCHING PATTERN "*.yaml")
  endif()
endforeach()
if(IS_DIRECTORY ${PROJECT_SOURCE_DIR}/config/examples)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/examples/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples
          FILES_MATCHING PATTERN "*.yaml")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_DOCDIR}")
  set(_pdr_examples "${CMAKE_INSTALL_DOCDIR}/examples")
else()
  set(_pdr_examples "\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DOCDIR}/examples")
endif()
install(CODE "
  if(EXISTS \"${_pdr_default_config}\")
    file(INSTALL DESTINATION \"${_pdr_examples}\" TYPE FILE FILES \"${_pdr_default_config}\")
  endif()
")

# The layout, for tests/systemd (which is configured before this file runs).
file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/systemd/install_layout.env CONTENT [[
# Generated by cmake/pdr_install.cmake: the install layout, read by tests/systemd.
PDR_SYSTEMD_UNIT_DIR='@PDR_SYSTEMD_UNIT_DIR@'
PDR_SYSUSERS_DIR='@PDR_SYSUSERS_DIR@'
PDR_PROGRAMS='@_pdr_programs@'
CMAKE_INSTALL_BINDIR='@CMAKE_INSTALL_BINDIR@'
PDR_BUILD_UNIT='@PDR_BUILD_UNIT@'
PDR_DEFAULT_CONFIG='@_pdr_default_config@'
]] @ONLY)
