# pdr::analysis: spectrum of e, line detection, f0 and τ estimation, the retuner. Depends on control.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
add_library(pdr_analysis decimator.cpp spectrum.cpp period_estimator.cpp retuner.cpp tuning_gate.cpp model_fit.cpp relay_estimate.cpp robust_tuning.cpp identification.cpp)
add_library(pdr::analysis ALIAS pdr_analysis)
target_link_libraries(pdr_analysis PUBLIC pdr::control PRIVATE PkgConfig::FFTW3)
pdr_target_defaults(pdr_analysis)
