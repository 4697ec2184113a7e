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
  string(REPLACE ";" "," _pdr_san "${PDR_SANITIZER}")
  # -fno-sanitize-recover=all: the first UBSan report aborts the process instead of printing and
  # going on, so every report fails the test that triggered it (ASan and TSan options: tools/test.sh).
  target_compile_options(pdr_sanitizers INTERFACE -fsanitize=${_pdr_san} -fno-sanitize-recover=all
                         -fno-omit-frame-pointer)
  target_link_options(pdr_sanitizers INTERFACE -fsanitize=${_pdr_san})
endif()

# Common settings of every pdr target.
function(pdr_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_link_libraries(${target} PRIVATE pdr::warnings pdr::sanitizers)
endfunction()
