#pragma once
/// @file
/// The paper's example (c), the forging manipulator's rotation axis, as the runtime tests' design:
/// example_c (paper_examples.hpp) at the loop's sample time, with the valve's output limits ±10
/// (= ±100 % spool).

#include "control/design.hpp"
#include "support/paper_examples.hpp"

namespace pdr::test {

inline control::Design manipulator_design(control::ControllerKind kind, double ts_s = 1e-3) {
  control::Design d = example_c(kind);
  d.ts_s = ts_s;
  d.limits.u_min = -10.0;
  d.limits.u_max = 10.0;
  return d;
}

}  // namespace pdr::test
