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
#include "control/reference_profile.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config::detail {

/// Largest e history (max_tau_s / Ts) accepted: 1e7 samples, 80 MB.
inline constexpr double kMaxHistorySamples = 1e7;

/// {kind: fopdt|ipdt|tf, ...}, checked to discretize at ts_s.
control::ModelSpec parse_model(const Loader& ld, const Field& f, double ts_s);
/// {value, at_s} or {steps: [{at_s, value}, ...]}, at_s in [0, duration_s).
std::vector<control::ReferenceProfile::Step> parse_reference(const Loader& ld, const Field& f, double duration_s);
/// {harmonics, steps, noise}; windows within [0, duration_s]. `extra_keys` are further keys of the
/// same map that the caller reads itself (pdr-plant's speed_proportional); they pass expect_map().
plant::Disturbance::Params parse_disturbance(const Loader& ld, const Field& f, double ts_s, double duration_s,
                                             const std::vector<std::string>& extra_keys = {});
/// controller.retuner: the retuner's knobs, and the cross-fade of a bumpless switch (`fade_s`, a
/// field of the design: reloads use it too).
void parse_retuner(const Loader& ld, const Field& f, double ts_s, analysis::Retuner::Params& retuner, double& fade_s);
/// controller: kind, lambda, beta, phi, tau_s (or auto), q, T_F, limits, pi, retuner (read into
/// `retuner`; it runs where analysis::runs_retuner(design)).
control::Design parse_controller(const Loader& ld, const Field& f, double ts_s, const control::ModelSpec& model,
                                 analysis::Retuner::Params& retuner);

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
can::FrameLayout parse_frames(const Loader& ld, const Field& f);

}  // namespace pdr::config::detail
