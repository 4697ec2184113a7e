#pragma once
/// @file
/// Scenario: one offline-simulation experiment (the true plant, the controller's design, the
/// reference, the disturbance and the metric windows), as plain validated values. No YAML here:
/// scenario_loader.hpp makes these from a file.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "control/design.hpp"
#include "plant/disturbance.hpp"

namespace pdr::config {

/// r(t) = value of the last step with at_s <= t (0 before the first).
struct ReferenceStep {
  double at_s = 0.0;   ///< start time, s
  double value = 0.0;  ///< set point, plant-output units
};

/// Where the metrics are taken (half-open windows of sample instants).
struct MetricsWindow {
  double from_s = 0.0;         ///< ISE/IAE/ITAE over [from_s, to_s)
  double to_s = 0.0;
  double steady_from_s = 0.0;  ///< ripple over [steady_from_s, duration_s)
};

/// A whole experiment.
/// Online identification of the periodic disturbance (`controller.retuner`), used when
/// `controller.tau_s: auto` (issue 3). Zero means "derive from the sample rate".
struct RetunerSettings {
  bool enabled = false;            ///< tau_s: auto
  int decimation = 0;              ///< e is analysed at sample_rate_hz / decimation; 0: to ≈ 25 Hz
  double window_s = 90.0;          ///< longest analysis window
  double min_window_s = 25.0;      ///< first analysis after this much clean data
  double segment_s = 20.0;         ///< Welch segment
  double update_period_s = 5.0;    ///< analyses run this often
  double settle_s = 10.0;          ///< no decision this long after a switch, onset or saturation
  double fade_s = 2.0;             ///< cross-fade of the bumpless switch
  double min_frequency_hz = 0.05;  ///< lines below are ignored
  double max_frequency_hz = 0.0;   ///< lines above are ignored; 0: 0.4 × the analysis rate
  double line_threshold = 10.0;    ///< peak / local noise floor
  double min_confidence = 0.5;     ///< engage / retune at or above this
  double residual_target = 0.05;   ///< residual at the highest harmonic the period error may leave
  int confirmations = 2;           ///< consecutive analyses to retune or disengage
};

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
  std::vector<ReferenceStep> reference;  ///< ascending at_s
  plant::Disturbance::Params disturbance;  ///< added at the plant input; ts_s set
  /// The controller as configured: kind, ts_s, model (= the `model` key, or the plant),
  /// λ, β, φ, τ, σ, a, b, T_F, limits, pi settings.
  control::Design controller;
  RetunerSettings retuner;          ///< used when controller.tau_s is `auto` (tau_s NaN)
  MetricsWindow metrics;

  /// Ts = 1/sample_rate_hz.
  double ts_s() const { return 1.0 / sample_rate_hz; }
  /// Number of simulated samples, round(duration_s / Ts).
  std::size_t samples() const;
  /// r(t) from `reference`.
  double reference_at(double t_s) const;
};

}  // namespace pdr::config
