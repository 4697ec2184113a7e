#pragma once
/// @file
/// Test support: many cases run in forked child processes, each under a CPU-time budget, so that a
/// case that hangs (spins), crashes, aborts or throws is reported as that case's failure and the
/// rest still run. The bound is CPU time (ITIMER_PROF: user + system time of the child), not a wall
/// clock that a loaded machine can break. Non-RT.

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace pdr::test {

/// What run_bounded() found.
struct BoundedRun {
  std::size_t cases = 0;              ///< cases run
  std::vector<std::string> failures;  ///< "case i: what went wrong", in case order
  std::size_t children = 0;           ///< child processes used (1 + one per killed child)
  double cpu_s = 0.0;                 ///< CPU time (user + system) of all the children
  double max_case_cpu_s = 0.0;        ///< the largest CPU time of one case
  std::size_t max_case = 0;           ///< which case that was
};

/// Runs check(i) for i in [0, n) in child processes: one child runs the cases in order until one of
/// them ends it, then a new child continues with the next case. A case passes when check(i) returns
/// "" and fails with what it returns otherwise, or when it throws (unexpected exception), exceeds
/// `cpu_budget_s` of CPU time (the child gets SIGPROF and dies), or kills the child in any other way
/// (a signal, std::abort, _exit). `memory_limit_bytes` > 0 limits what the child may map beyond what
/// it has at the fork (RLIMIT_AS: an allocation beyond it throws std::bad_alloc, or aborts under
/// AddressSanitizer, a failure either way).
/// The children inherit the parent's state (fork): start no threads before calling this.
/// `describe(i)`, when given, names case i in the failures of cases that ended their child (which
/// cannot say what they were).
BoundedRun run_bounded(std::size_t n, const std::function<std::string(std::size_t)>& check, double cpu_budget_s,
                       std::size_t memory_limit_bytes = 0,
                       const std::function<std::string(std::size_t)>& describe = {});

/// The CPU time (user + system) this process has used so far, s.
double process_cpu_s();

}  // namespace pdr::test
