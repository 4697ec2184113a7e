#include "runtime/cycle_clock.hpp"

#include <cerrno>
#include <stdexcept>
#include <time.h>

namespace pdr::runtime {
namespace {

timespec to_timespec(MonotonicClock::time_point t) noexcept {
  const auto ns = t.time_since_epoch().count();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return ts;
}

}  // namespace

MonotonicClock::time_point MonotonicClock::now() noexcept {
  timespec ts{};
  // CLOCK_MONOTONIC cannot fail with a valid timespec pointer.
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return time_point(std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec));
}

CycleClock::CycleClock(std::chrono::nanoseconds period) : period_(period) {
  if (period <= std::chrono::nanoseconds::zero()) {
    throw std::invalid_argument("CycleClock: period must be > 0 ns");
  }
  start();
}

void CycleClock::start() noexcept { start_at(Clock::now()); }

void CycleClock::start_at(TimePoint start) noexcept {
  start_ = start;
  deadline_ = start + period_;
  cycles_ = 0;
  skipped_total_ = 0;
}

CycleWake CycleClock::wait_next() noexcept {
  CycleWake wake;
  // Skip on grid: whole periods only, so every deadline stays start + k·period.
  wake.skipped = cycles_to_skip(Clock::now() - deadline_, period_);
  deadline_ += period_ * static_cast<std::int64_t>(wake.skipped);

  const timespec target = to_timespec(deadline_);
  // clock_nanosleep returns the error number (it does not set errno); a signal returns EINTR and
  // the absolute deadline makes the retry exact.
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &target, nullptr) == EINTR) {
  }
  wake.latency = Clock::now() - deadline_;
  wake.deadline = deadline_;

  deadline_ += period_;
  ++cycles_;
  skipped_total_ += wake.skipped;
  return wake;
}

}  // namespace pdr::runtime
