#pragma once
/// @file
/// ControlLoop: the daemon's PLC-style cycle. One object per process, built before the
/// RT thread starts; afterwards run_cycle() allocates nothing, takes no lock and makes no blocking
/// call: the only syscalls are the bus's non-blocking recvmsg/write and clock_gettime (run() adds
/// clock_nanosleep(TIMER_ABSTIME)).
///
/// One cycle, in this order:
///   1. bus.begin_cycle() (adopts a rebound socket); a published tuning is taken from the mailbox
///      and started as a bumpless switch when none is running; up to kCommandsPerCycle operator
///      commands (set-reference, enable, disable, reset-faults) are applied, each acknowledged by a
///      CommandApplied or CommandRefused event.
///   2. receive() up to max_rx_per_cycle frames: the encoder PDO and (source can) the PLC's
///      set-point PDO are decoded (the newest valid one wins), anything rejected is counted by reason
///      and reported; error frames, kernel drops and link faults
///      are counted and raise their (diagnostic) faults. An encoder without a speed in its frame
///      (settings.speed_from_position): y is the cycle's last position differentiated
///      (control/speed_from_position.hpp) over the grid points between the SYNCs the positions
///      answer (an overrun's skipped cycles included); after start, a gap that made the encoder
///      stale, or the encoder's loss or reset, a warm-up of about T_f gives no speed, and an
///      implausible speed is a rejected frame (OutOfRange). Only a frame that gives a speed is fresh.
///   3. safety: no valid encoder frame can have arrived for encoder_timeout → EncoderStale latches,
///      the valve gets the safe command (safe spool set-point, safe control word) and the controller
///      holds on it. A frame read in this cycle is credited with the time of the last cycle whose
///      reads drained the socket (the earliest it can have arrived; normally the previous cycle), so
///      the safe command follows the last valid frame *on the bus* by at most encoder_timeout (plus
///      this cycle's wake-up latency and work), not by the timeout plus a cycle;
///      the fault clears after recovery_cycles consecutive fresh frames and control resumes
///      bumplessly (Controller::hold / step). Until the first recovery_cycles fresh frames after
///      start the valve also gets the safe command (state "waiting for the encoder").
///   4. the reference: the source's target r* (the config's schedule, the PLC's set-point PDO, an
///      operator's set-reference), then the ReferenceProfile (rate and acceleration limit) gives r;
///      while the valve gets the safe command (or the axis is disabled) the profile is held at the
///      measured y, so control resumes from r = y (bumpless). u = Controller::step(r, y);
///      spool % = 100 u / valve_full_scale_units. An operator `disable` (or the PLC's enable bit
///      clear) gives the safe command as a fault does, with the controller on hold.
///      An identification experiment (identify, control/identification_experiment.hpp) watches the
///      controlled loop while it settles, then drives u itself (the controller on hold, r held at
///      y, the cycles flagged kCycleExperiment); the safe state or a disable ends it (Fault,
///      Disabled); once it drives, an abort or its excursion guard gives the safe command for one
///      cycle; then the controller resumes bumplessly from r = y. A tuning waits in the mailbox
///      for as long as it runs, settling included.
///   5. send the valve RPDO, then SYNC (the encoder answers it; the answer is read next cycle).
///   6. one CycleRecord to telemetry; the heartbeat advances.
///   With CANopen (settings.canopen, runtime/canopen_link.hpp): in 2 the nodes' heartbeats, EMCY,
///   SDO replies and the valve's status PDO go to the CanopenLink (and the service frames on to the
///   master); in 3 its supervision raises NodeLost, NodeReset, ValveFault (safe state) and
///   NodeEmergency, and the valve gets the safe command until every node is ready (booted by the
///   master, operational, heartbeat fresh); in 4 a CiA 408 valve is walked up to ACTIVE with the
///   safe spool set-point and the controller starts (bumplessly, from r = y) once it follows; in 5
///   pdrd's heartbeat and the master's queued frames go out after SYNC.
///   With source can, r* holds the measured speed until the PLC's first valid set-point frame; after
///   it, no valid set-point frame for reference.timeout → SetpointStale latches and r*
///   takes reference.on_timeout (hold the last r*, or ramp to timeout_value through the profile); it
///   stays latched, the PLC's frames ignored, until a reset-faults finds them fresh again.
/// Faults: EncoderStale and InternalError put the valve in its safe state; SetpointStale latches
/// until reset-faults; the others are diagnostic (counted, latched for at least diagnostic_hold so
/// that STATUS shows them, then cleared).

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "can/bus.hpp"
#include "can/bus_settings.hpp"
#include "control/controller.hpp"
#include "control/design.hpp"
#include "control/identification_experiment.hpp"
#include "control/reference_profile.hpp"
#include "control/reference_schedule.hpp"
#include "control/speed_from_position.hpp"
#include "runtime/canopen_link.hpp"
#include "runtime/cycle_clock.hpp"
#include "runtime/fault_latch.hpp"
#include "runtime/latency_histogram.hpp"
#include "runtime/param_mailbox.hpp"
#include "runtime/rt_setup.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::runtime {

/// Where the target r* comes from (reference.source).
enum class ReferenceSource : std::uint8_t {
  Config,  ///< the config's value or steps, timed from the loop's start
  Can,     ///< the cell PLC's set-point PDO (frames.setpoint)
  Socket,  ///< the control socket's set-reference
};
/// Name of a source ("config", "can", "socket"). RT-safe: wait-free.
const char* to_string(ReferenceSource s) noexcept;

/// What r* does when the PLC falls silent (reference.on_timeout).
enum class StaleAction : std::uint8_t {
  Hold,  ///< keep the last r*
  Ramp,  ///< go to timeout_value (through the profile)
};

/// The `reference` section: source, profile limits, set-point range and the PLC's timeout.
struct ReferenceSettings {
  ReferenceSource source = ReferenceSource::Config;
  std::vector<control::ReferenceSchedule::Step> steps{{0.0, 0.0}};  ///< source config: r*(k), ascending at_s
  double rate_limit_per_s = std::numeric_limits<double>::infinity();    ///< |ṙ| limit; inf: none
  double accel_limit_per_s2 = std::numeric_limits<double>::infinity();  ///< |r̈| limit; inf: none
  double min = -1e9;  ///< r* below is refused (set-reference) or rejected as OutOfRange (PDO)
  double max = 1e9;   ///< r* above likewise
  std::chrono::nanoseconds timeout{std::chrono::milliseconds(200)};  ///< source can: set-point staleness
  StaleAction on_timeout = StaleAction::Hold;
  double timeout_value = 0.0;  ///< StaleAction::Ramp: r* after a timeout
};

/// Everything the loop needs besides the controller's design (the `loop`, `valve`, `safety`,
/// `frames` and `reference` sections of pdrd.yaml).
struct LoopSettings {
  std::chrono::nanoseconds period{std::chrono::milliseconds(1)};  ///< cycle period (= controller Ts)
  can::FrameLayout frames{};                                       ///< SYNC, encoder, valve (and set-point) messages
  ReferenceSettings reference{};                                   ///< r*: source, profile, range, timeout
  bool start_enabled = true;              ///< operator enable at start (false: disabled until `enable`)
  double valve_full_scale_units = 10.0;   ///< controller units at ±100 % spool
  double safe_spool_percent = 0.0;        ///< spool set-point of the safe state
  std::uint16_t control_word_enable = 0x000F;  ///< control word while controlling
  std::uint16_t control_word_safe = 0x0000;    ///< control word in the safe state
  std::chrono::nanoseconds encoder_timeout{std::chrono::milliseconds(50)};  ///< staleness limit
  int recovery_cycles = 20;               ///< consecutive fresh frames that end the safe state
  int max_rx_per_cycle = 32;              ///< receive() calls per cycle at most
  std::chrono::nanoseconds diagnostic_hold{std::chrono::seconds(1)};  ///< diagnostic faults stay latched this long
  std::chrono::nanoseconds steady_after{std::chrono::seconds(1)};  ///< page faults are counted from here on
  /// CANopen (canopen.enabled): the RT half of the master. nullopt: raw mode.
  std::optional<CanopenLinkSettings> canopen;
  /// An encoder frame without a speed (frames.encoder.velocity_in_frame false): y is its position
  /// differentiated, once per cycle from the last position received in it. Its ts_s is the period.
  std::optional<control::SpeedFromPosition::Params> speed_from_position;
};

/// The queues between the RT loop and the supervisor's CANopen master (canopen_link.hpp).
struct CanopenQueues {
  SpscQueue<can_frame>& tx;      ///< master → bus: NMT, SDO requests
  SpscQueue<ServiceFrame>& rx;   ///< bus → master: the nodes' SDO replies, heartbeats, boot-ups, EMCY
};

/// A tuning for the RT thread (published by the supervisor: the retuner's or a SIGHUP reload's),
/// validated against the design before it is published; the switch fades over the design's
/// switch_fade_s.
struct TuningRequest {
  control::Controller::Tuning tuning{};
  std::uint64_t serial = 0;  ///< increasing; echoed in the TuningStarted / TuningDropped event
};
static_assert(std::is_trivially_copyable_v<TuningRequest>);

/// An operator's command for the RT thread (the supervisor's control socket), through an SPSC queue.
struct OperatorCommand {
  enum class Kind : std::uint8_t {
    SetReference,  ///< r* = value (source socket only)
    Enable,        ///< operator enable: control resumes bumplessly from r = y
    Disable,       ///< operator disable: the safe valve command, the controller on hold
    ResetFaults,   ///< clears the latched faults whose cause is gone (see ControlLoop::reset_faults)
    NodeBooted,    ///< CANopen master: the boot script of node `value` (a CanopenNode) ran
    NodeBooting,   ///< CANopen master: node `value` is being booted (again)
    Identify,      ///< start the identification experiment `experiment` (docs/commissioning.md)
    Abort,         ///< end the running experiment (once it drives: the safe command for a cycle), then the controller
  };
  Kind kind = Kind::Enable;
  double value = 0.0;         ///< SetReference: r*, plant-output units; NodeBooted/NodeBooting: CanopenNode
  std::uint64_t serial = 0;   ///< echoed in CommandApplied / CommandRefused (low 32 bits)
  /// Identify: the experiment (its u_min, u_max and rate_max_per_s are the controller's: the loop sets them).
  control::IdentificationExperiment::Params experiment{};
};
static_assert(std::is_trivially_copyable_v<OperatorCommand>);
/// Name of a command kind ("set-reference", "enable", "disable", "reset-faults", "node-booted",
/// "node-booting", "identify", "abort"). RT-safe: wait-free.
const char* to_string(OperatorCommand::Kind k) noexcept;

/// Why a command was refused (CommandRefused's a >> 8; see EventCode).
enum class CommandRefusal : std::uint8_t {
  WrongSource,  ///< set-reference while reference.source is not socket
  OutOfRange,   ///< r* outside [reference.min, reference.max], or not finite (or no such CANopen node)
  NotCanopen,   ///< a CANopen master's command while canopen is not enabled
  BadExperiment,      ///< identify: its parameters fail IdentificationExperiment::check
  ExperimentRunning,  ///< identify while an experiment runs
  NotControlling,     ///< identify while the axis is not under control (safe state, disabled) or a tuning switch runs
  NoExperiment,       ///< abort with no experiment running
};
const char* to_string(CommandRefusal r) noexcept;
/// The one rule for operator commands, applied by the RT loop and, to answer at once, by the
/// supervisor: set-reference needs source socket and a finite r* in [min, max]. RT-safe: wait-free.
std::optional<CommandRefusal> check_command(const OperatorCommand& c, const ReferenceSettings& r) noexcept;

/// Everything the loop counts: its counters (LoopCounters, also published live in LoopSnapshot)
/// and what only the end of a run reports. Written by the RT thread only (read it there or after
/// it stopped; the supervisor reads the live copies in Telemetry::snapshots).
struct LoopStats : LoopCounters {
  bool safe_sent_at_stop = false;        ///< run(): the bus took the safe command after the last cycle
  long steady_minor_faults = -1;         ///< minor page faults after steady_after (-1: not reached)
  long steady_major_faults = -1;         ///< major page faults after steady_after
  LatencyHistogram wake_latency;         ///< wake-up minus deadline
  LatencyHistogram exec_time;            ///< wake-up to end of work
};

/// Spool set-point in % for u in controller units: 100 u / full scale, with a float rounding at
/// exactly ±full scale mapped to ±100 % (the config refuses limits beyond the full scale).
/// RT-safe: wait-free.
double spool_of(double u, double full_scale_units) noexcept;

class ControlLoop {
 public:
  /// Builds the controller and sizes everything. Non-RT.
  /// @throws std::invalid_argument for a design the Controller refuses or inconsistent settings
  ///         (period ≠ design Ts, output limits beyond the valve's full scale, invalid frames, …).
  /// `commands`: the operator's commands (null: none, e.g. tests and benches without a supervisor).
  /// `canopen`: the master's queues, required when settings.canopen is set.
  ControlLoop(const LoopSettings& settings, const control::Design& design, can::Bus& bus, Telemetry& telemetry,
              ParamMailbox<TuningRequest>& tunings, SpscQueue<OperatorCommand>* commands = nullptr,
              const CanopenQueues* canopen = nullptr);

  /// Operator commands applied per cycle at most (the rest wait for the next cycle).
  static constexpr int kCommandsPerCycle = 8;
  /// A LoopSnapshot goes to Telemetry::snapshots about this often (every snapshot_every() cycles).
  static constexpr std::chrono::milliseconds kSnapshotPeriod{100};
  /// Cycles between two snapshots (at least 1).
  std::uint64_t snapshot_every() const noexcept { return snapshot_every_; }

  /// One cycle at time `t` since the loop's start (see the file comment). `wake_latency` is only
  /// recorded. RT-safe: wait-free (non-blocking bus I/O only).
  void run_cycle(std::chrono::nanoseconds t, std::chrono::nanoseconds wake_latency) noexcept;

  /// The fixed-rate loop on the calling thread (which rt_setup has made real-time): absolute
  /// deadlines, skip-on-grid, until `stop` is set or max_cycles have run (0: no limit); then the
  /// safe command is sent. One exception firewall: anything that escapes raises Fault::InternalError,
  /// sends the safe command and returns. RT-safe after start (clock_nanosleep is the only wait).
  void run(const std::atomic<bool>& stop, std::uint64_t max_cycles = 0) noexcept;

  /// Sends the safe valve command once (shutdown, firewall); false if the bus refused it.
  /// RT-safe: wait-free.
  bool send_safe_command() noexcept;

  /// Counters (the RT thread, or any thread after run() returned).
  const LoopStats& stats() const noexcept { return stats_; }
  /// Cycles completed; any thread. RT-safe: wait-free.
  std::uint64_t heartbeat() const noexcept { return heartbeat_.load(std::memory_order_acquire); }
  /// The latched faults; any thread may read, and the supervisor raises ParamRejected here.
  FaultLatch& faults() noexcept { return faults_; }
  const FaultLatch& faults() const noexcept { return faults_; }
  /// The controller (RT thread, or after run() returned).
  const control::Controller& controller() const noexcept { return controller_; }
  const LoopSettings& settings() const noexcept { return settings_; }
  /// True while the valve gets the safe command for a fault or while waiting for the encoder.
  /// RT-safe: wait-free.
  bool in_safe_state() const noexcept { return safe_; }
  /// y: the measured speed of the last valid frame (or the last differentiated position), rad/s
  /// (RT thread, or after run() returned).
  double measured() const noexcept { return y_; }
  /// True while the operator (or the PLC's enable bit) has disabled the axis. RT-safe: wait-free.
  bool disabled() const noexcept { return !operator_enabled_ || !plc_enabled_; }
  /// The RT half of the CANopen master; null in raw mode (RT thread, or after run() returned).
  const CanopenLink* canopen() const noexcept { return link_ ? &*link_ : nullptr; }
  /// The identification experiment, running or the last one (RT thread, or after run() returned).
  const control::IdentificationExperiment& experiment() const noexcept { return experiment_; }

 private:
  void emit(EventCode code, std::uint32_t a = 0, std::uint32_t b = 0, double x = 0.0) noexcept;
  void raise(Fault f) noexcept;
  void clear(Fault f) noexcept;
  void receive_frames() noexcept;
  void update_diagnostics() noexcept;
  void send_valve(double spool_percent, std::uint16_t control_word) noexcept;
  /// send(); Sent counts in `sent`, a fault is counted, raised and reported (`which`: 0 valve, 1 SYNC).
  void send_counted(const can_frame& frame, std::uint64_t& sent, std::uint32_t which) noexcept;
  void take_tuning() noexcept;
  void take_commands() noexcept;
  void push_snapshot() noexcept;
  void apply(const OperatorCommand& c) noexcept;
  /// reset-faults: clears SetpointStale when the PLC's frames are fresh, ParamRejected, and the
  /// diagnostic faults not seen in this cycle; returns the bits cleared. EncoderStale clears only by
  /// recovery and InternalError only by a restart.
  std::uint32_t reset_faults() noexcept;
  void on_setpoint_frame(const can_frame& frame) noexcept;
  bool setpoint_fresh() const noexcept;
  /// r for this cycle (step 4): the source's r*, then the profile; `controlling` false holds it at y.
  double reference(bool controlling) noexcept;
  /// CANopen, per cycle: the link's supervision → faults and events; true when every node is ready.
  bool supervise_nodes() noexcept;
  /// Speed from position (step 2): y from the cycle's last position; an implausible speed is a
  /// rejected encoder frame.
  void derive_speed() noexcept;
  /// An encoder frame refused: counted by reason, EncoderRejected raised (the caller emits the event).
  void reject_encoder(can::CodecStatus why) noexcept;
  /// identify: refused, or the experiment started (its phase Settling).
  std::optional<CommandRefusal> start_experiment(const OperatorCommand& c) noexcept;
  /// An experiment's cycle output: its phase changes and its end as events; a safe abort armed.
  void note_experiment(const control::IdentificationExperiment::Output& out,
                       control::IdentificationExperiment::Phase before) noexcept;

  LoopSettings settings_;
  control::Controller controller_;
  can::Bus& bus_;
  Telemetry& telemetry_;
  ParamMailbox<TuningRequest>& tunings_;
  SpscQueue<OperatorCommand>* commands_;
  FaultLatch faults_;
  LoopStats stats_;
  std::atomic<std::uint64_t> heartbeat_{0};

  // Per-cycle state (RT thread).
  std::uint64_t cycle_ = 0;
  std::int64_t now_ns_ = 0;
  double y_ = 0.0;                 ///< last valid encoder velocity
  std::optional<control::SpeedFromPosition> speed_;  ///< speed from position: the differentiator
  std::int64_t position_ = 0;      ///< speed from position: the cycle's last valid position
  bool position_arrived_ = false;  ///< speed from position: a valid frame arrived this cycle
  std::uint64_t sync_grid_ = 0;    ///< the grid index (t / period) of the last SYNC sent
  bool fresh_ = false;             ///< a valid frame arrived this cycle
  std::int64_t last_fresh_ns_ = 0; ///< the earliest arrival time of the last valid frame
  std::int64_t last_drain_ns_ = 0; ///< the last cycle whose reads drained the socket
  bool drained_ = false;           ///< this cycle's reads ended with an empty socket
  int fresh_run_ = 0;              ///< consecutive cycles with a fresh frame
  bool online_ = false;            ///< the encoder came up once (left "waiting")
  bool safe_ = true;
  bool frame_since_link_fault_ = true;
  control::ReferenceSchedule schedule_;  ///< source config: r*(k)
  control::ReferenceProfile profile_;     ///< the rate/acceleration limit on r
  double target_ = 0.0;                   ///< r* (sources can and socket)
  double r_target_ = std::numeric_limits<double>::quiet_NaN();  ///< this cycle's r* for LoopSnapshot (NaN: none yet)
  bool target_set_ = false;               ///< r* given (by a frame, a command, or at the first control)
  double plc_value_ = 0.0;                ///< the last valid set-point frame's value
  bool plc_seen_ = false;                 ///< a valid set-point frame arrived since start
  std::int64_t last_setpoint_ns_ = 0;     ///< earliest arrival of the last valid set-point frame
  std::uint64_t snapshot_every_ = 1;
  bool operator_enabled_ = true;
  bool plc_enabled_ = true;               ///< the PLC's enable bit (true without a command word)
  std::array<std::int64_t, kFaultCount> last_seen_ns_{};
  std::uint64_t reopens_seen_ = 0;
  std::int32_t last_exec_ns_ = 0;  ///< run(): work time of the previous cycle, for its record
  can_frame safe_frame_{};          ///< the safe valve command, encoded (and checked) at construction
  can_frame sync_frame_{};          ///< SYNC, encoded at construction
  std::optional<CanopenLink> link_;  ///< CANopen: the RT half of the master
  bool nodes_ready_ = false;         ///< CANopen: every node ready in this cycle
  bool valve_following_ = false;     ///< CANopen CiA 408: the valve follows the set-point (ACTIVE)
  std::int64_t valve_fault_since_ns_ = 0;  ///< the valve's fault (or the last automatic reset of it)
  int auto_resets_ = 0;                    ///< automatic valve fault resets since the last reset-faults
  control::IdentificationExperiment experiment_;  ///< identify: the running (or the last) experiment
  std::uint64_t experiment_serial_ = 0;           ///< the identify command's serial
  bool experiment_safe_ = false;                  ///< this cycle: an abort's safe command
  bool controlled_ = false;                       ///< the last cycle's u was the controller's
};

}  // namespace pdr::runtime
