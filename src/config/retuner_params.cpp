#include "config/retuner_params.hpp"

#include <algorithm>
#include <cmath>

namespace pdr::config {

analysis::Retuner::Params retuner_params(const RetunerSettings& rs, const control::Design& design) {
  analysis::Retuner::Params p;
  p.ts_s = design.ts_s;
  const double sample_rate_hz = 1.0 / design.ts_s;
  p.decimation = rs.decimation > 0 ? rs.decimation
                                   : std::max(1, static_cast<int>(std::lround(sample_rate_hz / 25.0)));
  const double rate = sample_rate_hz / p.decimation;
  p.window_s = rs.window_s;
  p.min_window_s = rs.min_window_s;
  p.update_period_s = rs.update_period_s;
  p.settle_s = rs.settle_s;
  p.confirmations = rs.confirmations;
  p.min_confidence = rs.min_confidence;
  p.fade_s = rs.fade_s;
  p.q_a = design.q_a;
  p.q_b = design.q_b;
  p.estimator.segment_s = rs.segment_s;
  p.estimator.min_frequency_hz = rs.min_frequency_hz;
  p.estimator.max_frequency_hz = rs.max_frequency_hz > 0.0 ? rs.max_frequency_hz : 0.4 * rate;
  p.estimator.line_threshold = rs.line_threshold;
  p.estimator.residual_target = rs.residual_target;
  p.estimator.dead_time_s = design.model.dead_time_s;
  p.estimator.tau_min_s = std::max(p.ts_s, design.kind == control::ControllerKind::ProposedLag
                                               ? design.lowpass_time_constant_s + p.ts_s
                                               : p.ts_s);
  p.estimator.tau_max_s = design.max_tau_or_default();
  return p;
}

}  // namespace pdr::config
