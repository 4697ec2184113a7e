#pragma once
/// @file
/// The paper's example (c), the forging manipulator's rotation axis, as a controller design for the
/// runtime tests: Pm = 0.3103 e^{-0.8342 s}/(0.8681 s + 1), λ = 0.5, β = 1, φ = 0.5, τ by eq. (26) for
/// f0 = 0.23 Hz, F_LP = 1/(0.2 s + 1), output limits ±10 (= ±100 % spool).

#include "control/design.hpp"

namespace pdr::test {

inline control::Design manipulator_design(control::ControllerKind kind, double ts_s = 1e-3) {
  control::Design d;
  d.kind = kind;
  d.ts_s = ts_s;
  d.model = {control::ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  d.lambda_s = 0.5;
  d.tau_s = 1.0 / 0.23 - 0.8342;
  d.lowpass_time_constant_s = 0.2;
  d.limits.u_min = -10.0;
  d.limits.u_max = 10.0;
  return d;
}

}  // namespace pdr::test
