#pragma once
/// @file
/// load_scenario(): YAML file + `--set key.path=value` overrides -> validated Scenario. Non-RT.
///
/// Every key is checked: its type, its range (nothing is clamped), and that it is known at all
/// (a typo is an error, not a silently ignored key). Errors throw ConfigError whose message
/// names the key path, the value, the allowed range and where the value came from (`file:line`,
/// or `--set key=value` for an override):
///
///   c.yaml:14: controller.lambda = -0.5: out of range; allowed: [1e-06, 100000] (s, C = Pm^-1/(lambda s), eq. 9)
///
/// The schema (units in the key names, seconds unless said otherwise):
///
///   description: text                      optional
///   sample_rate_hz: 1000                   [1, 1e6] Hz
///   duration_s: 120                        > 0
///   plant: {kind: fopdt, gain: K, time_constant_s: T, dead_time_s: L}   K/(Ts+1) e^{-Ls}
///          {kind: ipdt,  gain: K, time_constant_s: T, dead_time_s: L}   K/(Ts)   e^{-Ls}
///          {kind: tf, num: [..], den: [..], dead_time_s: L}             descending powers of s
///          |K| in [1e-9, 1e9]; T in [1e-6, 1e5] s; L 0 or [1e-6 s, 2^20 samples]; tf coefficients
///          0 or |c| in [1e-12, 1e12], poles and zeros at 0 or with 1/|s| in [1e-6, 1e5] s
///   model: {...}                           the controller's Pm e^{-Ls}, same form; default: plant
///   reference: {value: r, at_s: 0}         or {steps: [{at_s, value}, ...]} (at_s increasing)
///   disturbance:                           optional; added at the plant input
///     harmonics: [{amplitude: A, frequency_hz: f, phase_rad: φ}]   A sin(2πft + φ), A >= 0
///     steps: [{at_s: t, value: v}]
///     noise: {rms: σn, bandwidth_hz: f_b, seed: n}
///   controller:
///     kind: proposed                       pi | smith | astrom | proposed | proposed-lag
///     lambda: 0.5                          λ, s (required); [1e-6, 1e5]
///     beta: 1.0                            β, s (default 1); (Ts/2, 1e5]
///     phi: 0.5                             φ, s (default 0.5); 0 or [1e-6, 1e5]
///     tau_s: 3.5136                        τ, s (required); `auto`: found online by the retuner
///     q: {a: 0.25, b: 0.5, sigma_s: σ}     2a + b = 1; σ defaults to (L + τ)/2 (eq. 32)
///     lowpass_time_constant_s: 0.2         T_F of F_LP (default 0.2; 0 = none)
///     output_limits: [lo, hi]              default: none
///     rate_limit_per_s: r                  default: none
///     derivative_filter_s: γ               default: automatic
///     max_tau_s: t                         e-history size; default max(2(L + τ), 10, τ + 1); the
///                                          history (τ + 8 comb periods) is at most 2^24 samples
///     pi: {kp, ti_s, td_s, tau_c_s}        the pi baseline; default SIMC from the model
///     retuner: {decimation, window_s, min_window_s, segment_s, update_period_s, settle_s, fade_s,
///               min_frequency_hz, max_frequency_hz, line_threshold, min_confidence,
///               residual_target, confirmations}   with tau_s: auto only; analysis::Retuner::Params
///   metrics: {from_s: 0, to_s: 25, steady_from_s: 60}   defaults 0, duration, duration/2

#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "config/scenario.hpp"

namespace pdr::config {


/// Loads, overrides and validates a scenario. Non-RT.
/// @param path       YAML file
/// @param overrides  "key.path=value" strings applied to the YAML tree before validation, in
///                   order; the value is parsed as a YAML node (scalar or flow, e.g. `[-5, 5]`);
///                   a numeric path component indexes a sequence (`disturbance.harmonics.0.amplitude=1`).
/// @throws ConfigError for an unreadable file, a YAML syntax error, a malformed override or any
///         invalid, missing or unknown key.
Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides = {});

/// The same from YAML text (tests); `source_name` stands in for the file name in messages.
/// @throws ConfigError as load_scenario().
Scenario parse_scenario(const std::string& yaml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides = {});

}  // namespace pdr::config
