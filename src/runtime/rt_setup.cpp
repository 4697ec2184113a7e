#include "runtime/rt_setup.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>
#include <system_error>

namespace pdr::runtime {

namespace {

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

// Touches `bytes` of stack below the current frame so those pages are resident (and, after
// mlockall, locked): the loop's deepest call then never faults a fresh stack page in.
[[gnu::noinline]] void prefault_stack(std::size_t bytes) {
  constexpr std::size_t kChunk = 4096;
  unsigned char buf[kChunk];
  std::memset(buf, 0, kChunk);
  asm volatile("" : : "r"(buf) : "memory");  // keep the writes
  if (bytes > kChunk) prefault_stack(bytes - kChunk);
}

void fail_or_warn(const RtSettings& s, RtReport& r, const std::string& step, int err) {
  if (s.require_realtime) throw std::system_error(err, std::generic_category(), step + " (realtime.require_realtime)");
  r.warnings.push_back(step + ": " + errno_text(err));
}

}  // namespace

std::string check(const RtSettings& s) {
  if (!s.enabled) return "";
  const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
  if (s.priority < lo || s.priority > hi)
    return "priority " + std::to_string(s.priority) + " outside SCHED_FIFO's " + std::to_string(lo) + ".." + std::to_string(hi);
  const long online = sysconf(_SC_NPROCESSORS_CONF);
  for (int cpu : s.cpus)
    if (cpu < 0 || cpu >= online || cpu >= CPU_SETSIZE)
      return "cpu " + std::to_string(cpu) + " does not exist (this machine has CPUs 0.." + std::to_string(online - 1) + ")";
  return "";
}

RtReport apply_rt_settings(const RtSettings& s) {
  RtReport r;
  if (!s.enabled) return r;
  if (const std::string why = check(s); !why.empty()) {
    if (s.require_realtime) throw std::system_error(EINVAL, std::generic_category(), why);
    r.warnings.push_back(why);
    return r;
  }
  if (s.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) r.memory_locked = true;
    else fail_or_warn(s, r, "mlockall (raise LimitMEMLOCK / ulimit -l)", errno);
  }
  if (!s.cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int cpu : s.cpus) CPU_SET(cpu, &set);
    const int err = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (err == 0) r.affinity_set = true;
    else fail_or_warn(s, r, "CPU affinity", err);
  }
  sched_param sp{};
  sp.sched_priority = s.priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (err == 0) {
    r.scheduler_fifo = true;
    r.priority = s.priority;
  } else {
    fail_or_warn(s, r, "SCHED_FIFO priority " + std::to_string(s.priority) + " (raise LimitRTPRIO / ulimit -r)", err);
  }
  // Never touch more than the thread's stack holds (less a margin for the frames above us).
  std::size_t bytes = s.prefault_stack_bytes;
  pthread_attr_t attr;
  if (pthread_getattr_np(pthread_self(), &attr) == 0) {
    std::size_t size = 0;
    if (pthread_attr_getstacksize(&attr, &size) == 0 && size > 128 * 1024) bytes = std::min(bytes, size - 128 * 1024);
    pthread_attr_destroy(&attr);
  }
  prefault_stack(bytes);
  return r;
}

PageFaults thread_page_faults() noexcept {
  rusage u{};
  if (getrusage(RUSAGE_THREAD, &u) != 0) return {};
  return {u.ru_minflt, u.ru_majflt};
}

}  // namespace pdr::runtime
