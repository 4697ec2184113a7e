#pragma once
/// @file
/// WatchdogGate: decides when the supervisor may send WATCHDOG=1 — at half the interval systemd asked
/// for, and only if the RT loop's heartbeat advanced since the last ping. A stalled RT thread thus
/// stops the pings and systemd restarts the service after WatchdogSec. Non-RT (supervisor only).

#include <chrono>
#include <cstdint>

namespace pdr::app {

class WatchdogGate {
 public:
  using Clock = std::chrono::steady_clock;

  /// `interval`: WATCHDOG_USEC (zero: no watchdog, never ping).
  explicit WatchdogGate(std::chrono::microseconds interval) : interval_(interval) {}

  /// True when WATCHDOG=1 is to be sent now, given the heartbeat read now. Stalled heartbeats keep
  /// returning false (and stalled() true) until the loop advances again.
  bool should_ping(std::uint64_t heartbeat, Clock::time_point now) noexcept {
    if (interval_.count() <= 0 || now < next_) return false;
    next_ = now + interval_ / 2;
    if (heartbeat == last_pinged_) {
      stalled_ = true;
      return false;
    }
    stalled_ = false;
    last_pinged_ = heartbeat;
    return true;
  }
  /// The last decision withheld a ping because the heartbeat had not moved.
  bool stalled() const noexcept { return stalled_; }

 private:
  std::chrono::microseconds interval_;
  Clock::time_point next_{};
  std::uint64_t last_pinged_ = 0;
  bool stalled_ = false;
};

}  // namespace pdr::app
