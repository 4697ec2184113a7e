#pragma once
/// @file
/// The paper's examples (a) and (c) as controller designs at 1 kHz, for the control-block tests.
///   (a) P = e^{-8s}/s, λ = 0.5, β = 1, φ = 0.5, τ = 1, σ = 4.5, a = 0.25, b = 0.5; no F_LP is given
///       for (a): T_F = 0.005 s is the scenario's choice.
///   (c) P = 0.3103 e^{-0.8342s}/(0.8681s + 1), λ = 0.5, β = 1, φ = 0.5, τ = 1/0.23 - L = 3.5136 s
///       (eq. 26 for f0 = 0.23 Hz), F_LP = 1/(0.2s + 1).

#include "control/design.hpp"

namespace pdr::test {

inline constexpr double kExampleTs = 1e-3;

inline control::Design example_a(control::ControllerKind kind) {
  control::Design d;
  d.kind = kind;
  d.ts_s = kExampleTs;
  d.model = {control::ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
  d.lambda_s = 0.5;
  d.beta_s = 1.0;
  d.phi_s = 0.5;
  d.tau_s = 1.0;
  d.q_a = 0.25;
  d.q_b = 0.5;
  d.lowpass_time_constant_s = 0.005;
  return d;
}

inline control::Design example_c(control::ControllerKind kind) {
  control::Design d;
  d.kind = kind;
  d.ts_s = kExampleTs;
  d.model = {control::ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  d.lambda_s = 0.5;
  d.beta_s = 1.0;
  d.phi_s = 0.5;
  d.tau_s = 1.0 / 0.23 - 0.8342;
  d.lowpass_time_constant_s = 0.2;
  return d;
}

}  // namespace pdr::test
