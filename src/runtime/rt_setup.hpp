#pragma once
/// @file
/// rt_setup: makes the calling thread a real-time thread before its loop starts —
/// mlockall(MCL_CURRENT | MCL_FUTURE), SCHED_FIFO at a priority, CPU affinity — and pre-faults its
/// stack so the steady-state loop takes no page faults. Each failure is a warning in the report,
/// or, with `require_realtime`, an error that refuses the start. Non-RT (start-up only).

#include <cstddef>
#include <string>
#include <vector>

namespace pdr::runtime {

/// What the daemon's config asks for (`realtime:` section).
struct RtSettings {
  bool enabled = true;              ///< false: none of the below (a development run)
  int priority = 80;                ///< SCHED_FIFO priority, 1..99
  std::vector<int> cpus;            ///< CPU affinity of the RT thread; empty: not pinned
  bool lock_memory = true;          ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  bool require_realtime = false;    ///< refuse to start when any of the above fails
  std::size_t prefault_stack_bytes = 256 * 1024;  ///< stack touched once so it is resident
};

/// What rt_setup achieved.
struct RtReport {
  bool scheduler_fifo = false;        ///< SCHED_FIFO in effect
  int priority = 0;                   ///< the priority in effect
  bool memory_locked = false;         ///< mlockall succeeded
  bool affinity_set = false;          ///< pinned to RtSettings::cpus
  std::vector<std::string> warnings;  ///< one line per failure ("SCHED_FIFO 80: Operation not permitted ...")
  /// True when every requested step succeeded.
  bool complete() const noexcept { return warnings.empty(); }
};

/// Checks the settings (priority range, CPU ids against the online CPUs). Returns "" when valid,
/// else a message naming the field. Non-RT.
std::string check(const RtSettings& settings);

/// Applies the settings to the calling thread (and mlockall to the process). Non-RT.
/// @throws std::system_error naming the step that failed when `require_realtime` is set.
RtReport apply_rt_settings(const RtSettings& settings);

/// Minor and major page faults of the calling thread so far (getrusage(RUSAGE_THREAD)).
/// RT-safe: wait-free (one syscall that does not block).
struct PageFaults {
  long minor = 0;
  long major = 0;
};
PageFaults thread_page_faults() noexcept;

}  // namespace pdr::runtime
