#pragma once
/// @file
/// The daemon's log lines for what the RT thread reports (EventRecord → spdlog), and the fault
/// names of a FaultLatch bit set. Non-RT (the supervisor formats; the RT thread only pushes records).

#include <cstdint>
#include <string>

#include "runtime/telemetry.hpp"

namespace pdr::app {

/// "none", or the latched faults' names separated by commas ("EncoderStale,LinkDown").
std::string fault_list(std::uint32_t bits);

/// One log line (spdlog, with its level) for an RT event; `ts_s` converts its cycle to a time.
void log_event(const runtime::EventRecord& e, double ts_s);

}  // namespace pdr::app
