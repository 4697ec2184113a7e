#pragma once
/// @file
/// The three tiers of checks, after drake's DRAKE_ASSERT / DRAKE_DEMAND / throw:
///
///   PDR_ASSERT(cond)   a developer's invariant, checked in debug builds only (NDEBUG: compiled
///                      out, the condition is not evaluated). Allowed on the RT path.
///   PDR_DEMAND(cond)   an invariant that must hold in every build; a violation is a defect of pdr,
///                      not of the user's input: it prints where and aborts. Start-up code only
///                      (construction, wiring): never in a cycle.
///   throw              user input (config values, CLI, a design): std::invalid_argument naming the
///                      parameter, its value and the allowed range; ConfigError in src/config.

#include <cstdio>
#include <cstdlib>

namespace pdr::detail {

/// Prints the failed condition with its place and aborts. Non-RT.
[[noreturn]] inline void check_failed(const char* kind, const char* condition, const char* file, int line) noexcept {
  std::fprintf(stderr, "pdr: %s failed: %s at %s:%d\n", kind, condition, file, line);
  std::abort();
}

}  // namespace pdr::detail

/// Always on; start-up code only. A violation is a defect: it aborts with the condition and place.
#define PDR_DEMAND(condition)                                                                 \
  do {                                                                                        \
    if (!(condition)) [[unlikely]] ::pdr::detail::check_failed("PDR_DEMAND", #condition, __FILE__, __LINE__); \
  } while (false)

#ifdef NDEBUG
/// Debug builds only; the condition is not evaluated in release builds.
#define PDR_ASSERT(condition) \
  do {                        \
  } while (false && (condition))
#else
/// Debug builds only; the condition is not evaluated in release builds.
#define PDR_ASSERT(condition)                                                                 \
  do {                                                                                        \
    if (!(condition)) [[unlikely]] ::pdr::detail::check_failed("PDR_ASSERT", #condition, __FILE__, __LINE__); \
  } while (false)
#endif
