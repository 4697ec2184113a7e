// Bounded for months: the supervisor's retuner path — cycle records at the daemon's rate through
// the SPSC ring into Supervisor::on_cycles (the retuner's push/poll, tunings through the TuningGate
// into the mailbox, which an emulated RT side empties) and on_retuner (its events drained into the
// log, here a null sink at info level so every line is formatted) — for 24 simulated hours.
//
// How heap use is measured: glibc's mallinfo2() — uordblks (bytes in use in the arenas) + hblkhd
// (bytes in mmapped blocks), i.e. every live allocation of the process, FFTW's included — and the
// live operator-new allocations of this thread (new minus delete, tests/support/alloc_counter),
// sampled at the end of each simulated hour. After a warm-up of 2 h both must stay within a small
// band above the warm-up's maximum: nothing grows with run time.
//
// The disturbance changes so that every decision happens again and again: the gear's speed steps
// between 0.23 and 0.31 Hz every 3 h, the periodic part vanishes for 20 min every 5 h, the valve
// saturates for 30 s every 2 h, and noise runs throughout.
#include <malloc.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "app/supervisor_rig.hpp"
#include "support/alloc_counter.hpp"

#ifndef PDR_SOAK_HOURS
#define PDR_SOAK_HOURS 24
#endif

namespace pdr::app {
namespace {

std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

TEST(SupervisorSoakTest, HeapStaysFlatOverADayOfRetuning) {
  test::SupervisorRig rig("proposed", "auto", 1000);  // config/pdrd.yaml's rate
  auto logger = std::make_shared<spdlog::logger>("soak", std::make_shared<spdlog::sinks::null_sink_mt>());
  logger->set_level(spdlog::level::info);
  spdlog::set_default_logger(logger);
  const double ts = 1.0 / 1000.0;
  const std::uint64_t per_hour = 3600 * 1000, hours = PDR_SOAK_HOURS;
  std::mt19937_64 rng(24);
  std::normal_distribution<double> n01;
  double phase = 0.0, ar = 0.0;
  std::vector<std::size_t> heap, live;
  std::uint64_t k = 0, taken = 0;
  for (std::uint64_t h = 0; h < hours; ++h) {
    for (std::uint64_t i = 0; i < per_hour; ++i, ++k) {
      const double t = static_cast<double>(k) * ts;
      const double f0 = (static_cast<std::uint64_t>(t / 10800.0) % 2 == 0) ? 0.23 : 0.31;
      phase += 2.0 * std::numbers::pi * f0 * ts;
      const bool periodic = std::fmod(t, 18000.0) < 18000.0 - 1200.0;
      const bool saturated = std::fmod(t, 7200.0) > 7200.0 - 30.0;
      ar = 0.998 * ar + 0.063 * n01(rng) * 0.02;
      runtime::CycleRecord r;
      r.cycle = k;
      r.t_s = t;
      r.e = (periodic ? 0.1 * std::sin(phase) + 0.04 * std::sin(2.0 * phase + 0.5) : 0.0) + ar;
      r.flags = runtime::kCycleControlled | runtime::kCycleFresh | (saturated ? runtime::kCycleSaturated : 0u);
      while (!rig.telemetry.cycles.try_push(r)) {
        rig.supervisor->on_cycles();
        rig.supervisor->on_retuner();
        if (rig.tunings.take()) ++taken;  // the RT side takes what was published
      }
    }
    rig.supervisor->on_cycles();
    rig.supervisor->on_retuner();
    if (rig.tunings.take()) ++taken;
    heap.push_back(heap_in_use());
    live.push_back(test::thread_allocations() - test::thread_deallocations());
    std::printf("hour %2llu: heap in use %zu bytes, live allocations %zu, tunings published %llu\n",
                static_cast<unsigned long long>(h + 1), heap.back(), live.back(),
                static_cast<unsigned long long>(rig.supervisor->summary().tunings_published));
  }
  ASSERT_GE(hours, 3u);
  const std::size_t warm = 2;
  std::size_t heap_max = 0, live_max = 0;
  for (std::size_t i = 0; i < warm; ++i) {
    heap_max = std::max(heap_max, heap[i]);
    live_max = std::max(live_max, live[i]);
  }
  for (std::size_t i = warm; i < heap.size(); ++i) {
    EXPECT_LE(heap[i], heap_max + 64 * 1024) << "hour " << i + 1 << ": the heap grew";
    EXPECT_LE(live[i], live_max + 64) << "hour " << i + 1 << ": live allocations grew";
  }
  // It did work all day: engagements, retunes after the speed steps, disengagements.
  EXPECT_GE(rig.supervisor->summary().tunings_published, hours / 3);
  EXPECT_EQ(taken, rig.supervisor->summary().tunings_published);
  EXPECT_EQ(rig.supervisor->summary().records_seen, k);
  const analysis::Retuner* retuner = rig.supervisor->retuner();
  ASSERT_NE(retuner, nullptr);
  EXPECT_EQ(retuner->events_dropped(), 0u) << "drained, never dropped";
}

}  // namespace
}  // namespace pdr::app
