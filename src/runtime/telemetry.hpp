#pragma once
/// @file
/// Telemetry: the fixed-size records the RT thread hands to the non-RT supervisor.
/// Nothing is formatted or logged on the RT thread; it try_push()es these into SPSC rings and
/// counts what did not fit. The supervisor formats events with spdlog, feeds the retuner from the
/// cycle records, writes the optional trace and builds the STATUS line.

#include <cstdint>
#include <type_traits>

#include "runtime/spsc_queue.hpp"

namespace pdr::runtime {

/// One control cycle, as the loop saw it.
struct CycleRecord {
  std::uint64_t cycle = 0;     ///< cycle index since start
  double t_s = 0.0;            ///< cycle · period
  double r = 0.0;              ///< reference
  double y = 0.0;              ///< measured velocity (the last valid encoder value)
  double u = 0.0;              ///< command sent (controller units)
  double spool_percent = 0.0;  ///< command sent, % spool
  double e = 0.0;              ///< observer error e = y_1 - y (the retuner's input)
  double y_3 = 0.0;            ///< e^{-τs} e
  double u_2 = 0.0;            ///< periodic compensation
  double tau_s = 0.0;          ///< τ of the active tuning (0: compensation off)
  std::uint32_t faults = 0;    ///< FaultLatch::bits() after the cycle
  std::uint32_t flags = 0;     ///< kCycle* bits
  std::int32_t wake_latency_ns = 0;  ///< wake-up minus deadline
  std::int32_t exec_ns = 0;          ///< wake-up to the end of the work, of the previous cycle (run() only)
};
static_assert(std::is_trivially_copyable_v<CycleRecord>);

/// CycleRecord::flags bits.
inline constexpr std::uint32_t kCycleFresh = 1U << 0;       ///< a valid encoder frame arrived this cycle
inline constexpr std::uint32_t kCycleSafe = 1U << 1;        ///< the valve got the safe command
inline constexpr std::uint32_t kCycleSaturated = 1U << 2;   ///< the controller's command was limited
inline constexpr std::uint32_t kCycleSwitching = 1U << 3;   ///< a bumpless tuning switch is running
inline constexpr std::uint32_t kCycleControlled = 1U << 4;  ///< the controller computed u (not hold)
inline constexpr std::uint32_t kCycleDisabled = 1U << 5;    ///< the axis is disabled (operator or PLC): safe command

/// Something worth a log line. Codes and what a, b, x mean:
enum class EventCode : std::uint16_t {
  LoopStarted,        ///< a = period in µs
  EncoderOnline,      ///< first valid encoder frames: control starts; x = y
  FaultRaised,        ///< a = Fault
  FaultCleared,       ///< a = Fault
  EncoderRejected,    ///< a = can::CodecStatus, b = can_id
  RxFault,            ///< a = can::RxStatus, b = errno
  TxFault,            ///< a = can::TxStatus, b = 0 (valve) or 1 (SYNC)
  ErrorFrame,         ///< a = CAN_ERR_* class bits, b = controller byte (data[1])
  KernelDrops,        ///< a = frames dropped (SO_RXQ_OVFL) before a frame
  Overrun,            ///< a = grid points skipped
  TuningStarted,      ///< bumpless switch started; x = τ, b = 1 if compensation on
  TuningDropped,      ///< a = serial, b = control::U2Path::RequestStatus: why it was not started
  BusReopened,        ///< a fresh socket was adopted; a = reopens so far
  ExecOverBudget,     ///< a = exec time µs (over the period)
  LoopStopped,        ///< a = cycles run, b = 1 if the safe command was sent
  SetpointRejected,   ///< a = can::CodecStatus, b = can_id
  CommandApplied,     ///< a = OperatorCommand::Kind, b = serial (low 32 bits), x = r* (set-reference) or
                      ///< the fault bits cleared (reset-faults)
  CommandRefused,     ///< a = OperatorCommand::Kind | CommandRefusal << 8, b = serial, x = the value
};
/// Name of an event code. RT-safe: wait-free.
const char* to_string(EventCode c) noexcept;

/// One event.
struct EventRecord {
  std::uint64_t cycle = 0;
  EventCode code = EventCode::LoopStarted;
  std::uint32_t a = 0;
  std::uint32_t b = 0;
  double x = 0.0;
};
static_assert(std::is_trivially_copyable_v<EventRecord>);

/// The two rings between the RT thread (producer) and the supervisor (consumer).
struct Telemetry {
  /// Allocates both rings. Non-RT.
  Telemetry(std::size_t cycle_capacity, std::size_t event_capacity) : cycles(cycle_capacity), events(event_capacity) {}
  SpscQueue<CycleRecord> cycles;
  SpscQueue<EventRecord> events;
};

}  // namespace pdr::runtime
