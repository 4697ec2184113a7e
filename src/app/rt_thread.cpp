#include "app/rt_thread.hpp"

#include <exception>

namespace pdr::app {

RtThread::RtThread(runtime::ControlLoop& loop, const runtime::RtSettings& settings, std::uint64_t max_cycles) {
  static_assert(std::atomic<State>::is_always_lock_free);
  thread_ = std::thread([this, &loop, &settings, max_cycles] {
    try {
      report_ = runtime::apply_rt_settings(settings);
    } catch (const std::exception& ex) {
      error_ = ex.what();
      state_.store(State::Refused, std::memory_order_release);
      return;
    }
    state_.store(State::Running, std::memory_order_release);
    loop.run(stop_, max_cycles);  // noexcept: its own firewall sends the safe command
    state_.store(State::Finished, std::memory_order_release);
  });
}

RtThread::~RtThread() {
  stop();
  join();
}

void RtThread::join() {
  if (thread_.joinable()) thread_.join();
}

}  // namespace pdr::app
