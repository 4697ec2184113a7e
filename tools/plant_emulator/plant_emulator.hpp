#pragma once
/// @file
/// PlantEmulator: the manipulator's rotation axis as the CAN nodes pdrd talks to — a proportional
/// valve taking RPDOs, the hydraulic axis, and an encoder answering SYNCs — driven step by step by a
/// caller (pdr-plant's loop, a test, a bench). No threads, no clock, no allocation after construction.
///
///   spool  = valve command (% of stroke), saturated at ±saturation_percent, or fail_safe_percent
///            without a valid, enabled command (no RPDO yet, timed out, or enable bits cleared)
///   u(k)   = spool/100 · full_scale_units                      valve units (the controller's u)
///   d(k)   = Disturbance::step() (harmonics · |y(k)|/reference_speed with speed_proportional)
///   y      = G(s) e^{-Ls} (u + d)      angular velocity, rad/s   (PlantModel::zoh, exact ZOH, Ts)
///   θ      = G(s)/s e^{-Ls} (u + d)    angle, rad: the exact integral of y at the samples
///
/// Time is plant time, t = k Ts after k plant steps (Ts = 1/sample_rate_hz), never a wall clock: a
/// frame handled while k steps are done is stamped t = k Ts, so runs are deterministic and the
/// command timeout is exact (a command stamped at step k is followed through step k + n - 1 and the
/// valve is fail-safe from step k + n, n = ceil(command_timeout / Ts)).
///
/// Per plant step k: u(k), d(k) from y(k); a PlantSample {t_k, u, spool, d, y(k), reported y(k),
/// counts of θ(k), fail-safe} goes to the sink; then both models advance with u + d.
///
/// Frames (on_frame):
///   valve RPDO  decode_valve(): Ok -> the latest command (set-point, control word, stamp); anything
///               else is rejected and counted, and the previous command stays (and keeps ageing).
///   SYNC        check_sync(): timing realtime -> one encoder TPDO of y(k), θ(k) now;
///               timing sync -> advance steps_per_sync() plant steps, then the TPDO of the new state.
///               A frame on the SYNC id with another DLC is rejected and counted, not answered.
///   other ids   ignored and counted.
/// Encoder TPDO: position = round(θ · counts_per_rev / 2π), wrapped into the position field's width
/// as an integer of that width would wrap; velocity = y + n (n white, encoder.noise_rms_rad_s, one
/// draw per plant state reached, from a seeded generator) rounded to velocity_quantum_rad_s (if
/// set), then to the frame's scale. A value the layout cannot carry is not sent and is counted as
/// an encoder range fault (never clamped).
///
/// With `canopen.enabled` the encoder and the valve are CANopen slaves instead (canopen_profiles.hpp):
/// they boot pre-operational at the first poll(), take NMT and SDO from the master, send their
/// heartbeats, and exchange PDOs as the master mapped them, only while OPERATIONAL; the valve's
/// CiA 408 state machine gives the spool (the raw command timeout is replaced by its consumer of
/// pdrd's heartbeat and its fault reaction). Fault injection: canopen_encoder()/canopen_valve().

#include <linux/can.h>

#include <cstdint>
#include <string>

#include <optional>
#include <random>

#include "can/bus.hpp"
#include "config/plant_config.hpp"
#include "plant_emulator/canopen_profiles.hpp"
#include "control/plant_model.hpp"
#include "plant/disturbance.hpp"

namespace pdr::plant_emulator {

/// The true plant signals of one plant step (one CSV row).
struct PlantSample {
  double t_s = 0.0;               ///< t_k = k Ts, plant time
  double u_applied = 0.0;         ///< u(k), valve units (without d)
  double spool_percent = 0.0;     ///< spool position, % (after saturation / fail-safe)
  double d = 0.0;                 ///< d(k), plant-input units
  double y_true_rad_s = 0.0;      ///< y(k), rad/s
  double y_reported_rad_s = 0.0;  ///< y(k) as the encoder frame would carry it (quantized), rad/s
  std::int64_t position_counts = 0;  ///< θ(k) in counts, wrapped to the position field
  bool fail_safe = false;         ///< the valve was in its fail-safe position
};

/// Receives every PlantSample (pdr-plant's CSV writer). Called from the emulator's thread.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  /// One plant step. Must not block for long in pdr-plant's realtime loop.
  virtual void record(const PlantSample& sample) noexcept = 0;
};

/// Why the valve is (or is not) in its fail-safe position.
enum class ValveState : std::uint8_t {
  NoCommand,  ///< no valid RPDO received yet (start-up; not counted as an activation)
  Following,  ///< the spool follows the latest set-point
  TimedOut,   ///< no valid RPDO for command_timeout_ms: latched until the next valid one
  Disabled,   ///< the latest valid RPDO lacks enable_mask bits
};

/// "no command", "following", "timed out", "disabled". RT-safe: wait-free.
const char* to_string(ValveState state) noexcept;

/// Counters, all monotonically increasing.
struct EmulatorCounters {
  std::uint64_t plant_steps = 0;           ///< plant steps taken (k)
  std::uint64_t syncs_received = 0;        ///< valid SYNC frames
  std::uint64_t syncs_answered = 0;        ///< encoder TPDOs sent (TxStatus::Sent)
  std::uint64_t syncs_rejected = 0;        ///< frames on the SYNC id that check_sync() rejected
  std::uint64_t valve_applied = 0;         ///< valid valve RPDOs taken as the latest command
  std::uint64_t valve_rejected = 0;        ///< valve RPDOs decode_valve() rejected
  std::uint64_t fail_safe_activations = 0; ///< transitions Following -> TimedOut or Disabled
  std::uint64_t timeouts = 0;              ///< transitions into TimedOut
  std::uint64_t saturated_steps = 0;       ///< plant steps with the set-point beyond ±saturation_percent
  std::uint64_t encoder_range_faults = 0;  ///< replies not sent: a value the encoder layout cannot carry
  std::uint64_t tx_faults = 0;             ///< replies the bus did not send (TxStatus other than Sent)
  std::uint64_t rx_faults = 0;             ///< RxStatus faults (LinkDown, NoDevice, IoError)
  std::uint64_t rx_error_frames = 0;       ///< CAN error frames received
  std::uint64_t ignored_frames = 0;        ///< frames on other ids
};

class PlantEmulator {
 public:
  /// Frames handled per poll() at most, so that a flooded bus cannot stall a realtime tick.
  static constexpr int kMaxFramesPerPoll = 256;

  /// Builds the models (exact ZOH at Ts), the disturbance and the encoder scaling. The bus (and the
  /// sink, if any) must outlive the emulator. Non-RT.
  /// @throws std::invalid_argument for a configuration load_plant_config() would not return (an
  ///         invalid layout, a model that does not discretize, a non-integral steps_per_sync()).
  PlantEmulator(const config::PlantConfig& settings, can::Bus& bus, SampleSink* sink = nullptr);

  /// One tick of the caller's loop: poll(), then, with timing realtime, advance(). With timing sync
  /// it only polls: plant time moves with the SYNCs alone. RT-safe: wait-free (bounded bus reads).
  void step_tick() noexcept;
  /// bus.begin_cycle(), then receive() and on_frame() until the bus is empty, a receive fault, or
  /// kMaxFramesPerPoll frames. Returns the frames handled. RT-safe: wait-free.
  int poll() noexcept;
  /// Handles one received frame (see the file comment). RT-safe: wait-free.
  void on_frame(const can_frame& frame) noexcept;
  /// One plant step (see the file comment). RT-safe: wait-free.
  void advance() noexcept;

  /// Plant time t = k Ts, s. RT-safe: wait-free.
  double t_s() const noexcept { return static_cast<double>(counters_.plant_steps) * ts_s_; }
  /// y(k), rad/s. RT-safe: wait-free.
  double y_rad_s() const noexcept { return velocity_.output(); }
  /// θ(k), rad (not wrapped). RT-safe: wait-free.
  double angle_rad() const noexcept { return angle_.output(); }
  /// y(k) as the encoder reports it (quantized). RT-safe: wait-free.
  double y_reported_rad_s() const noexcept { return quantize_velocity(velocity_.output() + measurement_noise_); }
  /// θ(k) in counts as the encoder reports it (wrapped). RT-safe: wait-free.
  std::int64_t position_counts() const noexcept { return wrap_counts(angle_.output()); }
  /// θ(k) in counts, not wrapped (the CANopen encoder wraps it at its own range). RT-safe: wait-free.
  std::int64_t angle_counts() const noexcept;
  /// The valve's state after the last plant step. RT-safe: wait-free.
  ValveState valve_state() const noexcept { return state_; }
  /// The sample of the last plant step (all zero before the first). RT-safe: wait-free.
  const PlantSample& last_sample() const noexcept { return last_; }
  /// The counters. RT-safe: wait-free.
  const EmulatorCounters& counters() const noexcept { return counters_; }
  /// The configuration. RT-safe: wait-free.
  const config::PlantConfig& settings() const noexcept { return config_; }
  /// Plant step Ts, s. RT-safe: wait-free.
  double ts_s() const noexcept { return ts_s_; }
  /// n = ceil(command_timeout / Ts): steps a command is followed. RT-safe: wait-free.
  std::int64_t timeout_steps() const noexcept { return timeout_steps_; }

  /// True with canopen.enabled: the nodes below exist.
  bool canopen() const noexcept { return co_encoder_.has_value(); }
  /// The CANopen slaves, for fault injection and tests. Only with canopen() (aborts otherwise). Non-RT.
  EncoderNode& canopen_encoder();
  ValveNode& canopen_valve();
  /// Power-cycles a CANopen node (fault injection: "reset"): its defaults, a boot-up. RT-safe: wait-free.
  void power_cycle(bool valve) noexcept;

  /// The exit summary: SYNCs answered, valve frames applied/rejected, fail-safe activations,
  /// faults, plant time. One line, no newline. Non-RT.
  std::string summary() const;

 private:
  void reply() noexcept;
  double quantize_velocity(double y) const noexcept;
  std::int64_t wrap_counts(double angle_rad) const noexcept;

  config::PlantConfig config_;
  can::Bus& bus_;
  SampleSink* sink_;
  double ts_s_;
  control::PlantModel velocity_;  // G(s) e^{-Ls}
  control::PlantModel angle_;     // G(s)/s e^{-Ls}
  plant::Disturbance disturbance_;
  std::mt19937_64 noise_rng_;
  std::normal_distribution<double> noise_normal_{0.0, 1.0};
  double measurement_noise_ = 0.0;  ///< n of the present state y (drawn when it was reached)
  std::int64_t timeout_steps_;
  std::int64_t steps_per_sync_;
  double counts_per_rad_;
  double position_modulus_;  // 2^(8 · length_bytes) of the position field
  bool position_signed_;

  // The latest valid command.
  bool have_command_ = false;
  double setpoint_percent_ = 0.0;
  std::uint16_t control_word_ = 0;
  std::int64_t command_step_ = 0;  // plant step at which it was handled
  ValveState state_ = ValveState::NoCommand;

  PlantSample last_{};
  EmulatorCounters counters_{};

  // CANopen (canopen.enabled).
  void canopen_frame(const can_frame& frame) noexcept;
  std::optional<EncoderNode> co_encoder_;
  std::optional<ValveNode> co_valve_;
  bool co_started_ = false;
};

}  // namespace pdr::plant_emulator
