#pragma once
/// @file
/// RtThread: pdrd's real-time thread as an RAII object. Construction starts the thread, which runs
/// rt_setup (SCHED_FIFO, affinity, mlockall, stack pre-fault: apply_rt_settings) and then
/// ControlLoop::run() until stop() or max_cycles. The destructor stops and joins it, so no path —
/// an exception in the supervisor included — leaves a joinable thread behind (std::terminate) or an
/// RT loop running without its supervisor. The loop talks to the rest only through the telemetry
/// rings, the tuning mailbox, the fault latch and the heartbeat. Non-RT (the object; the thread it
/// starts is the RT thread).

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "runtime/control_loop.hpp"
#include "runtime/rt_setup.hpp"

namespace pdr::app {

class RtThread {
 public:
  enum class State : int {
    Starting,  ///< rt_setup is running
    Running,   ///< rt_setup done (report() valid), the loop runs
    Refused,   ///< rt_setup failed with require_realtime (error() says why): the loop never ran
    Finished,  ///< the loop returned (stopped, max_cycles, or its firewall caught an exception)
  };

  /// Starts the thread. `loop` and `settings` must outlive this object.
  RtThread(runtime::ControlLoop& loop, const runtime::RtSettings& settings, std::uint64_t max_cycles);
  ~RtThread();
  RtThread(const RtThread&) = delete;
  RtThread& operator=(const RtThread&) = delete;

  /// Any thread. RT-safe: wait-free.
  State state() const noexcept { return state_.load(std::memory_order_acquire); }
  /// Asks the loop to stop after its current cycle (it then sends the safe command). Any thread.
  void stop() noexcept { stop_.store(true, std::memory_order_release); }
  /// Waits for the thread (after stop(), or for max_cycles). Idempotent.
  void join();
  /// What rt_setup achieved; valid once state() is not Starting.
  const runtime::RtReport& report() const noexcept { return report_; }
  /// Why rt_setup refused; valid in state Refused.
  const std::string& error() const noexcept { return error_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<State> state_{State::Starting};
  runtime::RtReport report_;
  std::string error_;
  std::thread thread_;
};

}  // namespace pdr::app
