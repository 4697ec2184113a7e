#pragma once
/// @file
/// Fixed-rate absolute-deadline cycle clock on CLOCK_MONOTONIC.
///
/// Deadlines lie on the grid start + k·period. wait_next() sleeps with
/// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) to the next deadline and reports the wake-up
/// latency. Skip policy ("skip on grid"): if, when wait_next() is called, the next deadline was
/// already missed by more than one period, every grid point that has passed is dropped and
/// counted as skipped, and the clock sleeps to the first grid point still in the future. A miss
/// of at most one period runs the cycle at once (late) without skipping.

#include <chrono>
#include <cstdint>

namespace pdr::runtime {

/// A std::chrono clock that reads CLOCK_MONOTONIC directly (the clock clock_nanosleep uses).
struct MonotonicClock {
  using duration = std::chrono::nanoseconds;
  using rep = duration::rep;
  using period = duration::period;
  using time_point = std::chrono::time_point<MonotonicClock>;
  static constexpr bool is_steady = true;
  /// clock_gettime(CLOCK_MONOTONIC). RT-safe: wait-free.
  static time_point now() noexcept;
};

/// Result of one CycleClock::wait_next().
struct CycleWake {
  /// Wake-up time minus the deadline that was waited for (>= 0 when the kernel is on time; may
  /// exceed 0 by up to one period for a late, unskipped cycle).
  std::chrono::nanoseconds latency{0};
  /// Grid points dropped by the skip policy before this wake-up.
  std::uint64_t skipped{0};
  /// The deadline this wake-up belongs to.
  MonotonicClock::time_point deadline{};
};

/// Number of grid points to skip when the next deadline is `late` behind now: 0 if late <= period,
/// otherwise every passed grid point, floor(late / period) + 1. Pure. RT-safe: wait-free.
[[nodiscard]] constexpr std::uint64_t cycles_to_skip(std::chrono::nanoseconds late,
                                                     std::chrono::nanoseconds period) noexcept {
  if (late <= period) {
    return 0;
  }
  return static_cast<std::uint64_t>(late / period) + 1;
}

/// Fixed-rate cycle clock with absolute deadlines and a skip-on-grid overrun policy.
class CycleClock {
 public:
  using Clock = MonotonicClock;
  using TimePoint = Clock::time_point;

  /// Non-RT. @throws std::invalid_argument if period <= 0.
  explicit CycleClock(std::chrono::nanoseconds period);

  /// Anchors the grid at now: the first deadline is now + period. Resets the counters.
  /// RT-safe: wait-free.
  void start() noexcept;

  /// Anchors the grid at `start` (for tests and for aligning several clocks). RT-safe: wait-free.
  void start_at(TimePoint start) noexcept;

  /// Sleeps until the next deadline (skipping passed grid points, see the file comment) and
  /// returns the latency and the skip count. Retries on EINTR. RT-safe: wait-free apart from the
  /// intended clock_nanosleep(TIMER_ABSTIME).
  [[nodiscard]] CycleWake wait_next() noexcept;

  /// The cycle period. RT-safe: wait-free.
  [[nodiscard]] std::chrono::nanoseconds period() const noexcept { return period_; }
  /// The grid origin set by start(). RT-safe: wait-free.
  [[nodiscard]] TimePoint start_time() const noexcept { return start_; }
  /// The deadline the next wait_next() will wait for (before skipping). RT-safe: wait-free.
  [[nodiscard]] TimePoint next_deadline() const noexcept { return deadline_; }
  /// wait_next() calls since start(). RT-safe: wait-free.
  [[nodiscard]] std::uint64_t cycles() const noexcept { return cycles_; }
  /// Grid points skipped since start(). RT-safe: wait-free.
  [[nodiscard]] std::uint64_t skipped_total() const noexcept { return skipped_total_; }

 private:
  std::chrono::nanoseconds period_;
  TimePoint start_{};
  TimePoint deadline_{};
  std::uint64_t cycles_{0};
  std::uint64_t skipped_total_{0};
};

}  // namespace pdr::runtime
