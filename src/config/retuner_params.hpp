#pragma once
/// @file
/// The analysis::Retuner's parameters from the `controller.retuner` settings and the design: one
/// mapping for pdr-sim and pdrd, so both retune the same way. Non-RT.

#include "analysis/retuner.hpp"
#include "config/scenario.hpp"
#include "control/design.hpp"

namespace pdr::config {

/// Decimation to about 25 Hz unless set; estimator limits from the design (L, max τ, T_F).
analysis::Retuner::Params retuner_params(const RetunerSettings& settings, const control::Design& design);

}  // namespace pdr::config
