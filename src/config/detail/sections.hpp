#pragma once
/// @file
/// Parsers of the config sections that scenarios, pdrd and pdr-plant share: a model, a reference
/// profile, a disturbance, the controller and its retuner. Private to src/config. Non-RT.
/// Each throws ConfigError (see yaml_reader.hpp).

#include "config/detail/yaml_reader.hpp"
#include "config/scenario.hpp"
#include "control/design.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config::detail {

/// Largest e history (max_tau_s / Ts) accepted: 1e7 samples, 80 MB.
inline constexpr double kMaxHistorySamples = 1e7;

/// {kind: fopdt|ipdt|tf, ...}, checked to discretize at ts_s.
control::ModelSpec parse_model(const Loader& ld, const Field& f, double ts_s);
/// {value, at_s} or {steps: [{at_s, value}, ...]}, at_s in [0, duration_s).
std::vector<ReferenceStep> parse_reference(const Loader& ld, const Field& f, double duration_s);
/// {harmonics, steps, noise}; windows within [0, duration_s].
plant::Disturbance::Params parse_disturbance(const Loader& ld, const Field& f, double ts_s, double duration_s);
/// controller.retuner.
RetunerSettings parse_retuner(const Loader& ld, const Field& f, double ts_s);
/// controller: kind, lambda, beta, phi, tau_s (or auto), q, T_F, limits, pi, retuner.
control::Design parse_controller(const Loader& ld, const Field& f, double ts_s, const control::ModelSpec& model,
                                 RetunerSettings& retuner);

}  // namespace pdr::config::detail
