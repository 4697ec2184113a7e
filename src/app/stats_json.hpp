#pragma once
/// @file
/// What pdrd writes with --stats-json at exit: the loop's statistics (cycles, overruns, wake-up and
/// execution percentiles, page faults, faults, frames, safety, tuning, telemetry drops) as one JSON
/// object. Non-RT.

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "can/bus.hpp"
#include "config/daemon_config.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/rt_setup.hpp"

namespace pdr::app {

/// What the supervisor adds to the loop's own statistics.
struct RunSummary {
  runtime::RtReport rt;
  std::uint64_t tunings_published = 0;
  std::uint64_t tunings_rejected = 0;
  std::uint64_t reloads = 0;
  std::optional<double> f0_hz;
  std::uint64_t records_seen = 0;
  std::uint64_t retuner_events_dropped = 0;
  double wall_s = 0.0;
};

/// µs of a duration, for the log and the statistics.
inline double micros(std::chrono::nanoseconds d) { return static_cast<double>(d.count()) / 1000.0; }

/// The statistics as JSON (one line). Call after the RT thread has stopped.
std::string stats_json(const config::DaemonConfig& config, const runtime::ControlLoop& loop, const can::Bus& bus,
                       const RunSummary& summary);

}  // namespace pdr::app
