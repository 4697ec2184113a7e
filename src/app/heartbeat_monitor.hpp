#pragma once
/// @file
/// HeartbeatMonitor: tells the supervisor when the RT loop's heartbeat (cycles completed) stops
/// advancing for `stall_after`, and when it moves again, so that the log says so once per stall.
/// The stall timer starts at the first beat: before it, the RT thread is still in rt_setup
/// (mlockall, stack pre-fault: up to a second on a loaded machine), which is a slow start, not a
/// stall — READY is sent only at the first beat, and systemd's start timeout covers a start that
/// never comes. WATCHDOG=1 is decided separately (WatchdogGate). Non-RT (supervisor only).

#include <chrono>
#include <cstdint>

namespace pdr::app {

class HeartbeatMonitor {
 public:
  using Clock = std::chrono::steady_clock;
  enum class Change { None, Stalled, Resumed };

  explicit HeartbeatMonitor(std::chrono::milliseconds stall_after) : stall_after_(stall_after) {}

  /// The heartbeat read at `now`: Stalled once when it has not moved for stall_after since it
  /// last moved (never before the first beat), Resumed once when it moves again.
  Change update(std::uint64_t beat, Clock::time_point now) noexcept {
    if (beat != last_beat_) {
      last_beat_ = beat;
      last_change_ = now;
      if (stalled_) {
        stalled_ = false;
        return Change::Resumed;
      }
      return Change::None;
    }
    if (beat == 0 || stalled_ || now - last_change_ < stall_after_) return Change::None;
    stalled_ = true;
    return Change::Stalled;
  }
  bool stalled() const noexcept { return stalled_; }
  std::chrono::milliseconds stall_after() const noexcept { return stall_after_; }

 private:
  std::chrono::milliseconds stall_after_;
  std::uint64_t last_beat_ = 0;
  Clock::time_point last_change_{};
  bool stalled_ = false;
};

}  // namespace pdr::app
