#pragma once
/// @file
/// Scenario: one offline-simulation experiment (the true plant, the controller's design, the
/// reference, the disturbance and the metric windows), as plain validated values. No YAML here:
/// scenario_loader.hpp makes these from a file.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "analysis/retuner.hpp"
#include "control/design.hpp"
#include "control/reference_schedule.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config {

/// Where the metrics are taken (half-open windows of sample instants).
struct MetricsWindow {
  double from_s = 0.0;         ///< ISE/IAE/ITAE over [from_s, to_s)
  double to_s = 0.0;
  double steady_from_s = 0.0;  ///< ripple over [steady_from_s, duration_s)

  /// The defaults (config: metrics.*): the indices over the whole run, the ripple over its second half.
  static MetricsWindow defaults_for(double duration_s) { return {0.0, duration_s, 0.5 * duration_s}; }
};

/// A whole experiment.
struct Scenario {
  std::string path;                 ///< file it was loaded from
  std::string name;                 ///< file name without directory and extension
  std::string description;          ///< optional free text
  std::vector<std::string> overrides;  ///< the --set key=value strings applied, in order
  /// Where the controller's design came from, for a refusal of the design as a whole
  /// (config::design_refused): the controller section's file:line, then every --set applied.
  std::string design_origin;

  double sample_rate_hz = 1000.0;   ///< 1/Ts of the simulation and of the controller
  double duration_s = 0.0;          ///< simulated time
  control::ModelSpec plant;         ///< the true plant P(s) e^{-Ls}, simulated by exact ZOH
  bool model_is_plant = true;       ///< `model` absent: the controller's model equals the plant
  std::vector<control::ReferenceSchedule::Step> reference;  ///< r*, ascending at_s
  double reference_rate_limit_per_s = std::numeric_limits<double>::infinity();    ///< the profile's |ṙ| limit
  double reference_accel_limit_per_s2 = std::numeric_limits<double>::infinity();  ///< the profile's |r̈| limit
  plant::Disturbance::Params disturbance;  ///< added at the plant input; ts_s set
  /// The controller as configured: kind, ts_s, model (= the `model` key, or the plant),
  /// λ, β, φ, τ, σ, a, b, T_F, limits, pi settings.
  control::Design controller;
  analysis::Retuner::Params retuner;  ///< controller.retuner; runs where analysis::runs_retuner(controller)
  MetricsWindow metrics;

  /// Ts = 1/sample_rate_hz.
  double ts_s() const { return 1.0 / sample_rate_hz; }
  /// Number of simulated samples, round(duration_s / Ts).
  std::size_t samples() const;
};

}  // namespace pdr::config
