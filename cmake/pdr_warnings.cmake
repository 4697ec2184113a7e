# Warnings and sanitizers come from INTERFACE targets, never from global flags.
add_library(pdr_warnings INTERFACE)
add_library(pdr::warnings ALIAS pdr_warnings)
target_compile_options(pdr_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused -Woverloaded-virtual
  -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(PDR_WERROR)
  target_compile_options(pdr_warnings INTERFACE -Werror)
endif()

add_library(pdr_sanitizers INTERFACE)
add_library(pdr::sanitizers ALIAS pdr_sanitizers)
if(PDR_SANITIZER)
  # ASan and TSan cannot share a process; UBSan goes with ASan (tools/test.sh builds both trees).
  if(NOT PDR_SANITIZER MATCHES "^(address;undefined|undefined;address|address|undefined|thread)$")
    message(FATAL_ERROR "PDR_SANITIZER='${PDR_SANITIZER}': expected '', 'address;undefined' or 'thread'")
  endif()
  set(_pdr_san_list ${PDR_SANITIZER})
  if("undefined" IN_LIST _pdr_san_list)
    # Not part of GCC's -fsanitize=undefined, but UB all the same: a double out of an integer's
    # range converted to it (a config's 1e300 turned into a sample count, say).
    list(APPEND _pdr_san_list float-cast-overflow)
  endif()
  string(REPLACE ";" "," _pdr_san "${_pdr_san_list}")
  # -fno-sanitize-recover=all: the first UBSan report aborts the process instead of printing and
  # going on, so every report fails the test that triggered it (ASan and TSan options: tools/test.sh).
  target_compile_options(pdr_sanitizers INTERFACE -fsanitize=${_pdr_san} -fno-sanitize-recover=all
                         -fno-omit-frame-pointer)
  target_link_options(pdr_sanitizers INTERFACE -fsanitize=${_pdr_san})
  if("undefined" IN_LIST _pdr_san_list AND "address" IN_LIST _pdr_san_list)
    # GCC 12's shared libubsan, loaded next to libasan, runs as ASan's plugin and never opens
    # UBSAN_OPTIONS' log_path (its reports go to stderr only, where a child process's are easily
    # lost). Linked statically, each runtime writes its reports where log_path says.
    target_link_options(pdr_sanitizers INTERFACE -static-libasan -static-libubsan)
  endif()
endif()

# Common settings of every pdr target.
function(pdr_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_link_libraries(${target} PRIVATE pdr::warnings pdr::sanitizers)
endfunction()
