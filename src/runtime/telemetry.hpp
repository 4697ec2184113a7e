#pragma once
/// @file
/// Telemetry: the fixed-size records the RT thread hands to the non-RT supervisor.
/// Nothing is formatted or logged on the RT thread; it try_push()es these into SPSC rings and
/// counts what did not fit. The supervisor formats events with spdlog, feeds the retuner from the
/// cycle records, writes the optional trace and builds the STATUS line.

#include <array>
#include <cstdint>
#include <type_traits>

#include "runtime/fault_latch.hpp"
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
inline constexpr std::uint32_t kCycleSafe = 1U << 1;        ///< safe state: a fault gave the valve the safe command
inline constexpr std::uint32_t kCycleSaturated = 1U << 2;   ///< the controller's command was limited
inline constexpr std::uint32_t kCycleSwitching = 1U << 3;   ///< a bumpless tuning switch is running
inline constexpr std::uint32_t kCycleControlled = 1U << 4;  ///< the controller computed u (not hold)
inline constexpr std::uint32_t kCycleDisabled = 1U << 5;    ///< the axis is disabled (operator or PLC): safe command
inline constexpr std::uint32_t kCycleExperiment = 1U << 6;  ///< an identification experiment drove u (lead, excitation)

/// The loop's counters (LoopStats without its histograms): trivially copyable, so that the RT thread
/// can hand a copy to the supervisor (LoopSnapshot) while it runs. Written by the RT thread only.
struct LoopCounters {
  std::uint64_t cycles = 0;              ///< cycles run
  std::uint64_t skipped = 0;             ///< grid points skipped by the overrun policy
  std::uint64_t overruns = 0;            ///< wake-ups that skipped at least one grid point
  std::uint64_t exec_over_period = 0;    ///< cycles whose work took longer than the period
  std::uint64_t encoder_frames = 0;      ///< valid encoder frames
  std::uint64_t encoder_rejected = 0;    ///< encoder-id frames rejected by the codec
  std::array<std::uint64_t, 16> rejected_by_status{};  ///< by can::CodecStatus
  std::uint64_t setpoint_frames = 0;     ///< valid set-point frames (source can)
  std::uint64_t setpoint_rejected = 0;   ///< set-point-id frames rejected (codec, or outside [min, max])
  std::array<std::uint64_t, 16> setpoint_rejected_by_status{};  ///< by can::CodecStatus
  std::uint64_t setpoint_ignored = 0;    ///< valid set-point frames ignored while SetpointStale was latched
  std::uint64_t setpoint_stale_events = 0;  ///< SetpointStale raised
  std::uint64_t commands_applied = 0;    ///< operator commands applied
  std::uint64_t commands_refused = 0;    ///< operator commands refused (CommandRefused says why)
  std::uint64_t disabled_cycles = 0;     ///< cycles with the safe command because the axis was disabled
  std::uint64_t foreign_frames = 0;      ///< frames with another id (UDP carries everything)
  std::uint64_t error_frames = 0;        ///< CAN error frames
  std::uint64_t rx_faults = 0;           ///< receive() faults (LinkDown, NoDevice, IoError)
  std::uint64_t rx_discarded = 0;        ///< receive() Discarded
  std::uint64_t kernel_dropped = 0;      ///< frames the kernel dropped before ours (SO_RXQ_OVFL)
  std::uint64_t valve_sent = 0;          ///< valve frames queued
  std::uint64_t sync_sent = 0;           ///< SYNC frames queued
  std::uint64_t tx_faults = 0;           ///< send() faults
  std::uint64_t safe_cycles = 0;         ///< cycles with the safe command
  std::uint64_t stale_events = 0;        ///< EncoderStale raised
  std::uint64_t recoveries = 0;          ///< EncoderStale cleared
  std::uint64_t tunings_started = 0;     ///< bumpless switches started
  std::uint64_t tunings_dropped = 0;     ///< tunings taken but not started (TuningDropped says why)
  std::uint64_t events_dropped = 0;      ///< events that did not fit the ring
  std::uint64_t records_dropped = 0;     ///< cycle records that did not fit the ring
  std::uint64_t encode_failures = 0;     ///< valve commands that could not be encoded (safe frame sent)
  std::array<std::uint64_t, kFaultCount> fault_raised{};  ///< times each fault was raised
};
static_assert(std::is_trivially_copyable_v<LoopCounters>);

/// The identification experiment as the loop runs it (control::IdentificationExperiment's phase and
/// outcome as their underlying values: telemetry.hpp does not depend on control/).
struct ExperimentStatus {
  std::uint64_t serial = 0;   ///< the identify command's (0: none since start)
  std::uint8_t kind = 0;      ///< IdentificationExperiment::Kind
  std::uint8_t phase = 0;     ///< IdentificationExperiment::Phase
  std::uint8_t outcome = 0;   ///< IdentificationExperiment::Outcome
  double elapsed_s = 0.0;     ///< in the current phase
  double remaining_s = 0.0;   ///< the phases still to run, at least
  double u0 = 0.0;            ///< the operating point (from the lead on)
  double y0 = 0.0;
  std::uint64_t switches = 0; ///< relay: its switches
};
static_assert(std::is_trivially_copyable_v<ExperimentStatus>);

/// What the supervisor needs of the loop between records: the counters and the reference source's
/// state, pushed every ControlLoop::snapshot_every() cycles (the supervisor keeps the newest).
struct LoopSnapshot {
  std::uint64_t cycle = 0;       ///< the cycle it was taken after
  double t_s = 0.0;              ///< cycle · period
  LoopCounters counters{};
  double target = 0.0;           ///< r*, the reference before the profile (NaN: none yet)
  bool operator_enabled = true;  ///< the operator's enable (enable/disable)
  bool plc_enabled = true;       ///< the PLC's enable bit (true without a command word)
  bool plc_seen = false;         ///< a valid set-point frame arrived since start (source can)
  // CANopen (canopen.enabled; otherwise as initialised):
  bool canopen = false;               ///< the loop runs a CanopenLink
  std::uint16_t valve_status_word = 0;        ///< the CiA 408 valve's newest status word (0x6041)
  double valve_actual_spool_percent = 0.0;    ///< its actual spool (0x6301:01), % of stroke
  std::uint64_t valve_status_frames = 0;      ///< its status PDOs decoded
  std::array<double, 2> heartbeat_age_s{};    ///< encoder, valve: since their last heartbeat (-1: none)
  std::array<std::uint64_t, 2> node_drops{};  ///< encoder, valve: losses + resets since start (CanopenLink::drops)
  ExperimentStatus experiment{};              ///< identify: the running or the last experiment
};
static_assert(std::is_trivially_copyable_v<LoopSnapshot>);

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
  NodeLost,           ///< CANopen: a = CanopenNode, b = node id; x = ms since its last heartbeat
  NodeReset,          ///< CANopen: a = CanopenNode, b = node id (an unexpected boot-up)
  NodeEmergency,      ///< CANopen: a = CanopenNode | node id << 8, b = EMCY code | error register << 16
  ValveFault,         ///< CANopen: a = the valve's status word
  CanopenReady,       ///< CANopen with a CiA 408 valve: every node ready and the valve ACTIVE: control starts
  ValveFaultReset,    ///< CANopen: the loop sent the valve's fault reset itself (auto); a = attempt, b = max
  SpeedImplausible,   ///< speed from position: a position refused, b = can_id, x = the speed it gave, rad/s
  ExperimentPhase,    ///< identify: a = IdentificationExperiment::Phase entered, b = serial, x = y_0 (from Lead on)
  ExperimentEnded,    ///< identify: a = IdentificationExperiment::Outcome, b = serial, x = y at the end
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

/// The rings between the RT thread (producer) and the supervisor (consumer).
struct Telemetry {
  /// Allocates the rings. Non-RT.
  Telemetry(std::size_t cycle_capacity, std::size_t event_capacity)
      : cycles(cycle_capacity), events(event_capacity), snapshots(kSnapshotCapacity) {}
  /// Snapshots the ring holds: the supervisor keeps only the newest, so a few are enough.
  static constexpr std::size_t kSnapshotCapacity = 4;
  SpscQueue<CycleRecord> cycles;
  SpscQueue<EventRecord> events;
  SpscQueue<LoopSnapshot> snapshots;
};

}  // namespace pdr::runtime
