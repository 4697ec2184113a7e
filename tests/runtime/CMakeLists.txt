# pdr::runtime tests: one executable per *_test.cpp.
file(GLOB _pdr_runtime_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(_file ${_pdr_runtime_tests})
  get_filename_component(_name ${_file} NAME_WE)
  pdr_add_test(${_name} ${_file} LIBS pdr::runtime)
endforeach()
