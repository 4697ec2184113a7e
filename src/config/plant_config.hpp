#pragma once
/// @file
/// PlantConfig: what the plant emulator `pdr-plant` is made from (the emulated rotation axis, its
/// valve, disturbance, encoder, timing and CAN transport), and load_plant_config(), which makes one
/// from YAML + `--set key.path=value` overrides. Non-RT.
///
/// Every key is checked: its type, its range (nothing is clamped), and that it is known at all.
/// Errors throw ConfigError naming the key path, the value, the allowed range and `file:line` (or the
/// `--set` responsible):
///
///   manipulator.yaml:9: valve.saturation_percent = 120: out of range; allowed: (0, 100] (%)
///
/// The schema (docs/plant_emulator.md has the behaviour behind each key):
///
///   description: text                      optional
///   sample_rate_hz: 1000                   [1, 100000] Hz: plant integration rate (Ts = 1/rate)
///   timing: realtime                       realtime | sync
///   sync_period_us: 1000                   [1, 10000000]; timing: sync advances the plant this much per
///                                          SYNC; must be a whole number of plant steps
///   duration_s: 0                          [0, 1e9] s; 0 = until SIGTERM/SIGINT
///   plant: {kind: fopdt, gain, time_constant_s, dead_time_s}   (or ipdt, tf as in scenarios);
///                                          input u in valve units, output angular velocity rad/s;
///                                          order <= 5 (the encoder's angle integrates it: G(s)/s)
///   valve:                                 optional (defaults shown)
///     full_scale_units: 10                 [1e-9, 1e9]: u at +100 % spool
///     saturation_percent: 100              (0, 100] %: the spool saturates at ±this
///     fail_safe_percent: 0                 [-saturation_percent, saturation_percent] %
///     command_timeout_ms: 100              [one plant step (timing: sync: one sync period), 1e7] ms
///     enable_mask: 0x0001                  [0, 0xFFFF] and within the control word's range
///   disturbance:                           optional; added at the plant input (u + d)
///     harmonics: [{amplitude, frequency_hz, phase_rad, from_s, to_s}]
///     steps: [{at_s, value}]
///     noise: {rms, bandwidth_hz, seed}
///     speed_proportional: {reference_speed_rad_s: 0.8}   [1e-9, 1e9]; the periodic part scales with |y|/this
///   encoder:                               optional
///     counts_per_rev: 1048576              [1, 4294967296]
///     velocity_quantum_rad_s: 0            0 = the frame's velocity scale only, or [that scale, 1e9]
///     noise_rms_rad_s: 0                   white measurement noise on the reported speed, [0, 1e9]
///     noise_seed: 1                        its generator's seed, [0, 2^63]
///   bus: {transport: socketcan, interface: vcan0}          required (see parse_bus: sndbuf_bytes, ...)
///        {transport: udp, udp: {local: "127.0.0.1:20001", peer: "127.0.0.1:20000"}}
///   frames: {sync, encoder, valve}         optional; the daemon's schema (default CANopen-style layout)
///   canopen:                               optional: the encoder and the valve as CANopen slaves
///     encoder: {node_id: 0x10, speed: steps_per_s | steps_per_ms}   (0x6001 = encoder.counts_per_rev)
///     valve:   {node_id: 0x20, fault_reaction: hold | disable}      (on the loss of pdrd's heartbeat)

#include <cstdint>
#include <string>
#include <vector>

#include "can/bus_settings.hpp"
#include "config/config_error.hpp"
#include "control/design.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config {

/// How the emulated plant's time advances.
enum class PlantTiming : std::uint8_t {
  Realtime,  ///< on its own clock: one plant step every 1/sample_rate_hz (CLOCK_MONOTONIC deadlines)
  Sync,      ///< lockstep: each SYNC received advances the plant by sync_period_us
};

/// "realtime" or "sync".
const char* to_string(PlantTiming timing) noexcept;

/// The proportional valve between the daemon's RPDO and the plant input.
struct PlantValveSettings {
  double full_scale_units = 10.0;   ///< u (valve units) at +100 % spool
  double saturation_percent = 100.0;  ///< the spool saturates at ±this, %
  double fail_safe_percent = 0.0;   ///< spool position without valid, enabled commands, %
  double command_timeout_ms = 100.0;  ///< no valid RPDO for this long: fail-safe, latched until the next one
  std::uint16_t enable_mask = 0x0001;  ///< control-word bits that must all be set to follow the set-point
};

/// The encoder node's resolution.
struct PlantEncoderSettings {
  std::uint64_t counts_per_rev = 1048576;  ///< position counts per revolution (2π rad)
  double velocity_quantum_rad_s = 0.0;     ///< extra velocity quantization; 0 = the frame's scale only
  double noise_rms_rad_s = 0.0;            ///< white noise on the reported speed (before the quantization)
  std::uint64_t noise_seed = 1;            ///< its generator's seed (a run is the same every time)
};

/// The periodic disturbance's amplitude proportional to the speed (a gear's eccentricity).
struct SpeedProportional {
  bool enabled = false;               ///< the key is present
  double reference_speed_rad_s = 0.8; ///< |y| at which the harmonics have their configured amplitude
};

/// pdr-plant as two CANopen slaves (tools/plant_emulator/canopen_profiles.hpp).
struct PlantCanopenSettings {
  bool enabled = false;
  std::uint8_t encoder_node = 0x10;
  bool speed_steps_per_ms = false;  ///< 0x6030:01 as INT16 steps/ms (else INT32 steps/s)
  std::uint8_t valve_node = 0x20;
  bool fault_reaction_disable = false;  ///< on the loss of pdrd's heartbeat: FAULT_DISABLED (else FAULT_HOLD)
};

/// A whole pdr-plant configuration, validated.
struct PlantConfig {
  std::string path;                    ///< file it was loaded from
  std::vector<std::string> overrides;  ///< the --set key=value strings applied, in order
  std::string description;             ///< optional free text

  double sample_rate_hz = 1000.0;        ///< plant integration rate, Hz
  PlantTiming timing = PlantTiming::Realtime;  ///< how plant time advances
  std::int64_t sync_period_us = 1000;    ///< plant time per SYNC with timing: sync, µs
  double duration_s = 0.0;               ///< run length in plant time; 0 = until a signal
  control::ModelSpec plant;              ///< G(s) e^{-Ls}: u (valve units) -> angular velocity (rad/s)
  PlantValveSettings valve;              ///< the valve
  plant::Disturbance::Params disturbance;  ///< added at the plant input; ts_s = 1/sample_rate_hz
  SpeedProportional speed_proportional;  ///< optional scaling of the periodic part
  PlantEncoderSettings encoder;          ///< the encoder
  can::BusSettings bus;                  ///< transport
  can::FrameLayout frames;               ///< ids and signal placement
  PlantCanopenSettings canopen;          ///< CANopen slaves instead of the fixed frames

  /// Plant step Ts = 1/sample_rate_hz, s.
  double ts_s() const { return 1.0 / sample_rate_hz; }
  /// Plant steps per SYNC with timing: sync (sync_period_us · sample_rate_hz / 1e6, a whole number).
  std::int64_t steps_per_sync() const;
};

/// Loads, overrides and validates a plant configuration. Non-RT.
/// @param path       YAML file
/// @param overrides  "key.path=value" strings applied before validation, in order (as load_scenario()).
/// @throws ConfigError for an unreadable file, a YAML syntax error, a malformed override or any
///         invalid, missing or unknown key.
PlantConfig load_plant_config(const std::string& path, const std::vector<std::string>& overrides = {});

/// The same from YAML text (tests); `source_name` stands in for the file name in messages.
/// @throws ConfigError as load_plant_config().
PlantConfig parse_plant_config(const std::string& yaml_text, const std::string& source_name,
                               const std::vector<std::string>& overrides = {});

}  // namespace pdr::config
