#pragma once
/// @file
/// pdrd's configuration (config/pdrd.yaml): YAML -> validated DaemonConfig. Non-RT.
///
/// Every key is checked for type, range (nothing is clamped) and that it is known; errors throw
/// ConfigError naming the key path, the value, the allowed range and file:line (config_error.hpp).
///
///   description: text
///   loop:      {rate_hz: 1000, max_rx_per_cycle: 32}
///   realtime:  {enabled: true, priority: 80, cpus: [1], lock_memory: true, require_realtime: false,
///               prefault_stack_kib: 256}
///   bus:       {transport: socketcan, interface: can0, sndbuf_bytes: 0, rcvbuf_bytes: 0, require_link_up: true,
///               bitrate_bps: 500000 (for the bus-load check; default: the interface's own)}
///              {transport: udp, udp: {local: "127.0.0.1:20000", peer: "127.0.0.1:20001"}}
///   frames:    {sync: {id: 0x080}, encoder: {id: 0x190, velocity: {scale: 1e-4, ...}}, valve: {id: 0x220, ...},
///               setpoint: {id: 0x211, value: {scale: 1e-4, ...}, command: {byte_offset: 4, enable_bit: 0}}}
///   model:     {kind: fopdt, gain: K, time_constant_s: T, dead_time_s: L}     (or ipdt, tf)
///   reference: {source: config | can | socket, value: 0.8 or steps: [{at_s, value}, ...] (config only,
///               t from the loop's start), rate_limit_per_s, accel_limit_per_s2, min, max,
///               timeout_ms, on_timeout: hold | ramp, timeout_value (can only)}   rad/s
///   controller: as in the scenarios (kind, lambda, beta, phi, tau_s | auto, q, lowpass_time_constant_s,
///               output_limits, rate_limit_per_s, max_tau_s, retuner: {...}); Ts = 1/loop.rate_hz
///   valve:     {full_scale_units: 10, safe_percent: 0, control_word_enable: 0x000F, control_word_safe: 0x0000}
///   safety:    {encoder_timeout_ms: 50, recovery_cycles: 20, diagnostic_hold_ms: 1000}
///   telemetry: {status_period_s: 1, cycle_ring: 16384, event_ring: 1024}   rings of 16 to 2^20 records
///   control:   {enabled: true, socket: /run/pdr/pdrd.sock, group: pdr, mode: 0660, start_enabled: true,
///               max_clients: 16, max_request_bytes: 65536, max_output_bytes: 1048576,
///               request_timeout_s: 5, idle_timeout_s: 600}
///   canopen:   {enabled: true, node_id: 1, heartbeat_producer_ms: 50, nodes: {encoder: {...}, valve: {...}}}
///              (config/detail/canopen_section.hpp, docs/canopen.md); absent: raw mode
///   identification: {record_dir: /var/lib/pdr, lambda_margin: 1.5, max_record_s: 600, warmup_s: 10}  (docs/commissioning.md)
///
/// On SIGHUP the daemon reloads the file; only the tuning (controller.tau_s and controller.q, with a
/// fixed tau_s) may change while running — restart_required() lists any other key that changed.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "can/bus_load.hpp"
#include "can/bus_settings.hpp"
#include "canopen/boot_script.hpp"
#include "config/config_error.hpp"
#include "analysis/retuner.hpp"
#include "control/controller.hpp"
#include "control/design.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/rt_setup.hpp"

namespace pdr::config {

/// The supervisor's settings.
struct TelemetrySettings {
  double status_period_s = 1.0;       ///< STATUS= and the log's status line this often
  std::size_t cycle_ring = 16384;     ///< cycle records in flight (RT -> supervisor)
  std::size_t event_ring = 1024;      ///< events in flight
};

/// The control socket (docs/control_socket.md): served by the supervisor, never by the RT thread.
struct ControlSettings {
  /// Where the socket is when `control.socket` is not set: kSocketName in the unit's
  /// RuntimeDirectory (systemd sets $RUNTIME_DIRECTORY; /run/pdr for systemd/pdrd.service). Without
  /// either (pdrd started by hand) there is no socket.
  static constexpr const char* kSocketName = "pdrd.sock";
  bool enabled = true;            ///< false: no socket (set-reference, enable, … unavailable)
  std::string socket;             ///< path; empty: the default above
  std::string group;              ///< the socket file's group; empty: the process's
  unsigned mode = 0660;           ///< the socket file's permission bits
  std::size_t max_clients = 16;
  std::size_t max_request_bytes = 65536;
  std::size_t max_output_bytes = 1 << 20;
  double request_timeout_s = 5.0;  ///< a started request line must end within this
  double idle_timeout_s = 600.0;   ///< a client silent this long (not subscribed) is closed
};

/// Identification experiments run by pdrd (docs/commissioning.md; app/identifier.hpp).
struct IdentificationSettings {
  /// Where each experiment's record (CSV) and model (YAML) are written; empty: the unit's
  /// StateDirectory ($STATE_DIRECTORY), and without it (pdrd started by hand) no files.
  std::string record_dir;
  double lambda_margin = 1.5;   ///< the λ proposed: certificate × this < 1 over the ±3σ box
  double max_record_s = 600.0;  ///< an experiment longer than this (settling timeout + lead + duration) is refused
  double warmup_s = 10.0;       ///< the loop's cycles before the experiment that the record keeps (the fit's warm-up; > L)
};

/// A validated pdrd.yaml.
struct DaemonConfig {
  std::string path;                   ///< file it was loaded from
  std::string description;
  double rate_hz = 1000.0;            ///< loop rate = 1/Ts
  runtime::RtSettings realtime;
  can::BusSettings bus;
  runtime::LoopSettings loop;         ///< period, frames, reference, valve, safety
  control::Design controller;         ///< kind, model, Ts, tuning, limits (tau_s NaN: auto)
  analysis::Retuner::Params retuner;  ///< controller.retuner; runs where analysis::runs_retuner(controller)
  TelemetrySettings telemetry;
  ControlSettings control;
  IdentificationSettings identification;
  canopen::MasterSettings canopen;    ///< enabled false: raw mode
  /// Where the controller's design came from, for a refusal of the design as a whole
  /// (config::design_refused): the controller section's file:line, then every --set applied.
  std::string design_origin;
  /// Each top-level key (and each controller key as "controller.<key>") in canonical YAML form,
  /// for restart_required().
  std::map<std::string, std::string> canonical;

  /// The tuning a fixed tau_s gives (compensation off with tau_s: auto until the retuner engages).
  control::Controller::Tuning tuning() const;
};

/// Loads and validates a daemon config. @throws ConfigError.
DaemonConfig load_daemon_config(const std::string& path, const std::vector<std::string>& overrides = {});
/// The same from text (tests). @throws ConfigError.
DaemonConfig parse_daemon_config(const std::string& yaml_text, const std::string& source_name,
                                 const std::vector<std::string>& overrides = {});

/// Builds what pdrd builds from `config` before it opens the bus — the control loop with its
/// Controller (every stability check), the telemetry rings and, with tau_s: auto, the retuner — so
/// that `pdrd --check` refuses what a start would. Non-RT.
/// @throws ConfigError (design_refused(): key "controller" or "controller.retuner" at design_origin).
void check_daemon_setup(const DaemonConfig& config);

/// The spool counts the controller may command — its output limits and the safe set-point, through
/// valve.full_scale_units and frames.valve.spool's scale — which a CiA 408 valve's limits must
/// enclose (canopen::valve_script). Non-RT.
canopen::SpoolRange spool_counts(const DaemonConfig& config);

/// The periodic frames of `config` on the bus (what the bus-load check counts): per cycle SYNC, the
/// encoder's PDO, the valve's command, with CANopen the valve's status; the PLC's set-point counted
/// once per cycle (its real period is the PLC program's: the worst case pdrd can read); with CANopen
/// the heartbeats of pdrd and of both nodes. Non-RT.
std::vector<can::PeriodicFrame> periodic_frames(const DaemonConfig& config);
/// The bus-load verdict (can/bus_load.hpp): bus.bitrate_bps, else the interface's own bitrate from
/// the kernel (a netlink query). Non-RT.
can::BusLoad bus_load(const DaemonConfig& config);

/// With loop.speed_from_position: what the differentiated position adds to the loop, for --check and
/// the start's log — its lag (against the model's dead time, which is to include it), the noise of
/// the counts' rounding and the speed beyond which a position is refused; `warning` when the lag is
/// more than 10 % of the dead time. nullopt without it. Non-RT.
struct SpeedSourceNote {
  std::string text;
  bool warning = false;
};
std::optional<SpeedSourceNote> speed_source_note(const DaemonConfig& config);

/// Keys whose values differ between the running and a reloaded config and that cannot change
/// without a restart (everything but controller.tau_s and controller.q with a fixed tau_s).
std::vector<std::string> restart_required(const DaemonConfig& running, const DaemonConfig& reloaded);

}  // namespace pdr::config
