#pragma once
/// @file
/// Parsers of the config sections that scenarios, pdrd and pdr-plant share: a model, a reference
/// profile, a disturbance, the controller and its retuner. Private to src/config. Non-RT.
/// Each throws ConfigError (see yaml_reader.hpp).

#include "config/detail/yaml_reader.hpp"
#include "can/bus_settings.hpp"
#include "analysis/retuner.hpp"
#include "config/scenario.hpp"
#include "control/design.hpp"
#include "control/reference_schedule.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config::detail {

// Physical bounds shared by the sections (each parser says which of its keys use which, and why).

/// Time constants of a hydraulic axis and of its controller's filters (T, lambda, beta, phi, T_F,
/// gamma, Ti, Td, tau_c), s: a lag under 1 us is none at any sample rate pdr runs (<= 1 MHz), one
/// over 1e5 s (28 h) belongs to no axis. Between them the design's polynomials keep their
/// coefficients within ~1e±11 of each other, where root finding, the Tustin and ZOH maps, SIMC and
/// the argument-principle counts are accurate (1e-308 gave "LinearFilter: coefficients must be
/// finite", 1e308 "count_rhp_zeros: no convergence", a 5e5 s lag SIMC gains whose loop polynomial
/// vanished at s = 0 to within rounding: "count_rhp_zeros: f(0) = 0").
inline constexpr double kMinTimeConstantS = 1e-6;
inline constexpr double kMaxTimeConstantS = 1e5;
/// |K| of a model and pi.kp, in the config's units: beyond 1e±9 a unit error, and the design's
/// 1/K (in C, M and Pm^-1) and K·u products come near the double range.
inline constexpr double kMinGain = 1e-9;
inline constexpr double kMaxGain = 1e9;
/// |value| of signals in the config's units (references, disturbances, limits, full scales):
/// beyond 1e9 a unit error; the loop's sums (C's integrator, ISE) stay far from overflow.
inline constexpr double kMaxSignal = 1e9;
/// A tf model's coefficients: 0, or |c| in [1e-12, 1e12] (products of two stay within 1e±24).
inline constexpr double kMinCoefficient = 1e-12;
inline constexpr double kMaxCoefficient = 1e12;
/// A model's dead time in samples: its input history (the plant's and the delayed internal model's
/// delay lines) holds L/Ts doubles; 2^20 is 8 MiB each.
inline constexpr double kMaxDeadTimeSamples = 1 << 20;
/// The Controller's e history in samples (tau, eight comb periods for the warm start, a chunk): at
/// most 2^24 doubles, 128 MiB (the daemon locks it in memory).
inline constexpr double kMaxHistorySamples = 1 << 24;

/// Reads a value that is 0 (off) or within [lo, hi]. @throws ConfigError naming both.
double zero_or(const Loader& ld, const Field& f, double lo, double hi, const std::string& unit);

/// {kind: fopdt|ipdt|tf, ...}, checked to discretize at ts_s.
control::ModelSpec parse_model(const Loader& ld, const Field& f, double ts_s);
/// A reference section as pdrd and the scenarios share it: r*'s schedule and the profile's limits.
struct ReferenceSpec {
  std::vector<control::ReferenceSchedule::Step> steps;                  ///< empty when `steps_optional` and absent
  double rate_limit_per_s = std::numeric_limits<double>::infinity();    ///< absent: no limit
  double accel_limit_per_s2 = std::numeric_limits<double>::infinity();  ///< absent: no limit
};
/// {value, at_s} or {steps: [{at_s, value}, ...]}, at_s in [0, last_at_s) (`at_unit` says what
/// that bound is: the simulation's duration, or pdrd's longest run), and rate_limit_per_s /
/// accel_limit_per_s2 (> 0, units/s and units/s²). `extra_keys` are read by the caller (pdrd's
/// source, range and timeout); with `steps_optional` neither value nor steps is required.
ReferenceSpec parse_reference(const Loader& ld, const Field& f, double last_at_s, const std::string& at_unit,
                              const std::vector<std::string>& extra_keys = {}, bool steps_optional = false);
/// The longest a run of pdrd or of pdr-plant without a duration is planned for, s (31.7 years): the
/// bound of times given from the start (reference steps, disturbance windows), so that their sample
/// index stays well inside an int64 at any sample rate.
inline constexpr double kMaxRunS = 1e9;
/// {harmonics, steps, noise}; windows within [0, duration_s]. `extra_keys` are further keys of the
/// same map that the caller reads itself (pdr-plant's speed_proportional); they pass expect_map().
plant::Disturbance::Params parse_disturbance(const Loader& ld, const Field& f, double ts_s, double duration_s,
                                             const std::vector<std::string>& extra_keys = {});
/// controller.retuner: the retuner's knobs, and the cross-fade of a bumpless switch (`fade_s`, a
/// field of the design: reloads use it too).
void parse_retuner(const Loader& ld, const Field& f, double ts_s, analysis::Retuner::Params& retuner, double& fade_s);
/// controller: kind, lambda, beta, phi, tau_s (or auto), q, T_F, limits, pi, retuner (read into
/// `retuner`; it runs where analysis::runs_retuner(design)). `model_key` is where `model` came from
/// ("model", or a scenario's "plant"), for messages about its dead time.
control::Design parse_controller(const Loader& ld, const Field& f, double ts_s, const control::ModelSpec& model,
                                 const std::string& model_key, analysis::Retuner::Params& retuner);

/// An integer written in decimal or as 0x… hex, within [lo, hi]. @throws ConfigError.
std::uint64_t parse_integer(const Loader& ld, const Field& f, std::uint64_t lo, std::uint64_t hi);
/// A boolean (true/false). @throws ConfigError.
bool parse_bool(const Loader& ld, const Field& f);
/// bus: {transport: socketcan|udp, interface, sndbuf_bytes, rcvbuf_bytes, require_link_up,
///       udp: {local: "addr:port", peer: "addr:port", accept_any_sender}}.
/// `default_local_port`/`default_peer_port` fill a udp address given without a port.
can::BusSettings parse_bus(const Loader& ld, const Field& f, std::uint16_t default_local_port,
                           std::uint16_t default_peer_port);
/// frames: {sync: {id, extended, dlc}, encoder: {id, extended, dlc, position: {...}, velocity: {...}},
///          valve: {id, extended, dlc, control_word: {...}, spool: {...}}}; every part optional
/// (defaults: the CANopen-style layout of can/bus_settings.hpp).
can::FrameLayout parse_frames(const Loader& ld, const Field& f, can::FrameLayout defaults = {});

}  // namespace pdr::config::detail
