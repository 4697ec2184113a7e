# pdr::runtime tests: one executable per *_test.cpp. All labelled threaded (run under TSan too): the
# layer is the RT/supervisor boundary (SPSC queue, mailbox, ControlLoop with a plant thread).
file(GLOB _pdr_runtime_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(_file ${_pdr_runtime_tests})
  get_filename_component(_name ${_file} NAME_WE)
  pdr_add_test(${_name} ${_file} LIBS pdr::runtime THREADED)
endforeach()
