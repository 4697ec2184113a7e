# pdr::canopen tests: codecs against the byte layouts of CiA 301/408 (and frames seen from other
# stacks), the boot script against a scripted slave. In-process, no kernel CAN.
foreach(_t nmt sdo emcy cia408 node_boot boot_script)
  pdr_add_test(${_t}_test ${_t}_test.cpp LIBS pdr::canopen)
endforeach()
