#include "analysis/robust_tuning.hpp"

#include <cmath>
#include <complex>
#include <limits>
#include <optional>
#include <numbers>
#include <stdexcept>

#include "common/format.hpp"
#include "control/controller.hpp"
#include "control/robustness.hpp"
#include "control/stability.hpp"

namespace pdr::analysis {

namespace {

/// A parameter set of the uncertainty box.
struct Corner {
  double k, t, l;
};

std::complex<double> model_response(ModelStructure s, const Corner& c, double w) {
  using namespace std::complex_literals;
  const std::complex<double> jw = 1i * w;
  const std::complex<double> delay = std::exp(-jw * c.l);
  return s == ModelStructure::Fopdt ? c.k * delay / (c.t * jw + 1.0) : c.k * delay / jw;
}

std::vector<Corner> box(const ModelFit& f, double n) {
  const Corner mid{f.gain.value, f.time_constant.value, f.dead_time.value};
  const double dk = n * f.gain.sigma, dt = n * f.time_constant.sigma, dl = n * f.dead_time.sigma;
  std::vector<Corner> out;
  const bool fopdt = f.structure == ModelStructure::Fopdt;
  for (int sk : {-1, 1})
    for (int sl : {-1, 1})
      for (int st : fopdt ? std::vector<int>{-1, 1} : std::vector<int>{0})
        out.push_back({mid.k + sk * dk, std::max(1e-9, mid.t + st * dt), std::max(0.0, mid.l + sl * dl)});
  // The centre's axes: one parameter at a time (a corner need not be the worst at every ω).
  out.push_back({mid.k + dk, mid.t, mid.l});
  out.push_back({mid.k - dk, mid.t, mid.l});
  out.push_back({mid.k, mid.t, mid.l + dl});
  out.push_back({mid.k, mid.t, std::max(0.0, mid.l - dl)});
  if (fopdt) {
    out.push_back({mid.k, mid.t + dt, mid.l});
    out.push_back({mid.k, std::max(1e-9, mid.t - dt), mid.l});
  }
  return out;
}

}  // namespace

std::string LambdaChoice::report() const {
  const auto n = [](double v) { return format_number(v); };
  if (!found)
    return "λ: none of the grid is robust to the identified uncertainty (best λ = " + n(lambda_s) +
           " s, max |Δ H| = " + n(worst) + "): identify again with less noise or a longer record";
  std::string s = "λ = " + n(lambda_s) + " s: the smallest on the grid with max over the ±3σ box of |Δ(jω) H(jω)| = " +
                  n(worst) + " (at ω = " + n(omega_at_worst_rad_s) + " rad/s) below 1/margin; nominal certificate |Δ| < " +
                  n(nominal_admissible);
  if (at_grid_start)
    s += "; at the grid's lower end (L/10): the identified uncertainty allows a faster λ, and the valve's rate and "
         "the measurement noise decide";
  return s;
}

LambdaChoice choose_lambda(const control::Design& base, const ModelFit& fit, const LambdaSettings& ls) {
  control::Design d = base;
  d.model = fit.model();
  const double l = std::max(fit.dead_time.value, d.ts_s);
  const double lo = ls.lambda_min_s > 0.0 ? ls.lambda_min_s : l / 10.0;
  const double hi = ls.lambda_max_s > 0.0 ? ls.lambda_max_s : 5.0 * l;
  const int n = std::max(2, ls.grid);
  const std::vector<Corner> corners = box(fit, ls.sigmas);
  const Corner mid{fit.gain.value, fit.time_constant.value, fit.dead_time.value};
  LambdaChoice best;
  best.worst = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    d.lambda_s = lo * std::pow(hi / lo, static_cast<double>(i) / (n - 1));
    std::optional<control::Controller> ctl;
    try {
      ctl.emplace(d);
    } catch (const std::invalid_argument&) {
      best.table.push_back({d.lambda_s, std::numeric_limits<double>::infinity(), false});
      continue;
    }
    const auto h = [&](double w) {
      const std::complex<double> hw = control::uncertainty_loop(*ctl, w);
      const std::complex<double> p0 = model_response(fit.structure, mid, w);
      double m = 0.0;
      for (const Corner& c : corners) m = std::max(m, std::abs((model_response(fit.structure, c, w) / p0 - 1.0) * hw));
      return std::complex<double>(m, 0.0);
    };
    const double period = ctl->compensating() ? d.model.dead_time_s + ctl->tuning().tau_s : l;
    const control::RobustnessCertificate c =
        control::certify(h, 2.0 * std::numbers::pi / period, std::numbers::pi / d.ts_s);
    best.table.push_back({d.lambda_s, c.max_abs_h, true});
    const bool passes = c.max_abs_h * ls.margin < 1.0;
    if (passes || c.max_abs_h < best.worst) {
      best.lambda_s = d.lambda_s;
      best.worst = c.max_abs_h;
      best.omega_at_worst_rad_s = c.omega_at_max_rad_s;
      best.nominal_admissible = control::certificate(*ctl).admissible_delta;
    }
    if (passes) {
      best.found = true;
      best.at_grid_start = i == 0;
      break;
    }
  }
  return best;
}

}  // namespace pdr::analysis
