#include "control/robustness.hpp"

#include <algorithm>
#include <numbers>

namespace pdr::control {

std::complex<double> uncertainty_loop(const Controller& ctl, double w) {
  const std::complex<double> p0 = ctl.delayed_model_response(w);
  const std::complex<double> c = ctl.c_response(w);
  switch (ctl.design().kind) {
    case ControllerKind::Pi: return -p0 * c / (1.0 + p0 * c);
    case ControllerKind::Smith: return -p0 * c / (1.0 + c * ctl.model_response(w));
    case ControllerKind::Astrom: {
      const std::complex<double> m = ctl.m_response(w);
      return -p0 * m / (1.0 + p0 * m);
    }
    case ControllerKind::Proposed:
    case ControllerKind::ProposedLag: {
      const std::complex<double> m = ctl.m_response(w);
      if (!ctl.tuning().compensation) return -p0 * m / (1.0 + p0 * m);
      const std::complex<double> forward =
          (ctl.tau_response(w) * c + ctl.u2_tap_response(w) * ctl.q_response(w) * ctl.inverse_response(w)) /
          (1.0 + c * ctl.model_response(w));
      return -p0 * (forward + m) / (1.0 + p0 * m);
    }
  }
  return 0.0;
}

RobustnessCertificate certificate(const Controller& ctl) {
  const Design& d = ctl.design();
  const double l = d.model.dead_time_s;
  // The loop's ripple in ω comes from the longest delay in it: L + τ while compensating, else L.
  const double period = ctl.compensating() ? l + ctl.tuning().tau_s : std::max(l, d.ts_s);
  return certify([&ctl](double w) { return uncertainty_loop(ctl, w); }, 2.0 * std::numbers::pi / period,
                 std::numbers::pi / d.ts_s);
}

}  // namespace pdr::control
