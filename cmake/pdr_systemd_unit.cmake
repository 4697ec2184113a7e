# pdr_generate_unit(TEMPLATE OUTPUT PREFIX): configure systemd/pdrd.service.in for the install prefix
# PREFIX, so ExecStart= names the binary and the config where that prefix puts them. The absolute
# directories follow GNUInstallDirs' own rules (GNUInstallDirs_get_absolute_install_dir): prefix /usr
# gives /usr/bin and /etc, /opt/pdr gives /opt/pdr/bin and /etc/opt/pdr, others <prefix>/etc.
#
# Included twice: at configure time by pdr_install.cmake (the build-tree copy, for the configured
# prefix) and at install time by the install(CODE) rule there, so that `cmake --install --prefix P`
# installs a unit for P. At install time the caller first sets CMAKE_INSTALL_{BINDIR,SYSCONFDIR,
# DOCDIR,LIBDIR} to the configure-time values (LIBDIR only so that GNUInstallDirs need not probe
# the target architecture, which script mode does not know).
if(NOT COMMAND GNUInstallDirs_get_absolute_install_dir)
  include(GNUInstallDirs)
endif()

function(pdr_generate_unit template output prefix)
  set(CMAKE_INSTALL_PREFIX "${prefix}")
  foreach(_dir BINDIR SYSCONFDIR DOCDIR)
    GNUInstallDirs_get_absolute_install_dir(CMAKE_INSTALL_FULL_${_dir} CMAKE_INSTALL_${_dir} ${_dir})
  endforeach()
  configure_file("${template}" "${output}" @ONLY)
endfunction()

# pdr_full_sysconfdir(VAR PREFIX): CMAKE_INSTALL_FULL_SYSCONFDIR for the install prefix PREFIX.
function(pdr_full_sysconfdir var prefix)
  set(CMAKE_INSTALL_PREFIX "${prefix}")
  GNUInstallDirs_get_absolute_install_dir(_full CMAKE_INSTALL_SYSCONFDIR SYSCONFDIR)
  set(${var} "${_full}" PARENT_SCOPE)
endfunction()
