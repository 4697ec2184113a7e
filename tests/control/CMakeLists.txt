# One test file per source file of src/control (owned by the control-block tests).
file(GLOB _control_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(_t ${_control_tests})
  get_filename_component(_name ${_t} NAME_WE)
  pdr_add_test(${_name} ${_t} LIBS pdr::control)
endforeach()
