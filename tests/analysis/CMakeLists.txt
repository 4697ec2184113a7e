# One test file per source file of src/analysis (decimator, spectrum, period_estimator, retuner).
# synthetic.hpp holds the test signals with known truth (sums of sines, white and AR(1) noise).
file(GLOB _analysis_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(_t ${_analysis_tests})
  get_filename_component(_name ${_t} NAME_WE)
  if(_name STREQUAL "model_fit_test")
    # The fitted model's YAML is read back by the daemon's own config parser.
    pdr_add_test(${_name} ${_t} LIBS pdr::analysis pdr::config)
  elseif(_name STREQUAL "spectrum_test")
    # FFT plans made from several threads at once (FFTW's planner lock): TSan too.
    pdr_add_test(${_name} ${_t} LIBS pdr::analysis THREADED)
  else()
    pdr_add_test(${_name} ${_t} LIBS pdr::analysis)
  endif()
endforeach()
