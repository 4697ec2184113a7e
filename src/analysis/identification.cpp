#include "analysis/identification.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "common/format.hpp"

namespace pdr::analysis {

namespace {

constexpr double kOffGrid = 0.25;         ///< a sample further than this share of Ts from its grid point is refused
constexpr double kMaxFilledShare = 0.01;  ///< at most this share of grid points may lack a sample
constexpr double kRelayDisagreement = 0.10;

}  // namespace

IoRecord on_grid(const std::vector<double>& t, const std::vector<double>& u, const std::vector<double>& y,
                 const std::string& time_name) {
  if (u.size() != t.size() || y.size() != t.size()) throw std::invalid_argument("t, u and y differ in length");
  for (std::size_t i = 1; i < t.size(); ++i)
    if (!(t[i] > t[i - 1]))
      throw std::invalid_argument(time_name + " does not increase at " + format_number(t[i]));
  if (t.size() < 20) throw std::invalid_argument(std::to_string(t.size()) + " rows in the chosen stretch (at least 20)");
  // The grid: each row's index from the row before (the spacing rounded to whole samples of the
  // median spacing — robust, as rows are one or a few samples apart), then Ts as the least-squares
  // slope of t over those indices: a median of printed times is off by their rounding, which adds
  // up over a long record.
  std::vector<double> dt(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) dt[i - 1] = t[i] - t[i - 1];
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const double ts_median = dt[dt.size() / 2];
  std::vector<std::int64_t> idx(t.size(), 0);
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double steps = (t[i] - t[i - 1]) / ts_median;
    const auto n = static_cast<std::int64_t>(std::llround(steps));
    if (n < 1)
      throw std::invalid_argument("the row at " + time_name + " = " + format_number(t[i]) + " is " +
                        format_number(steps) + " samples after the one before: two rows on one grid point");
    idx[i] = idx[i - 1] + n;
  }
  double sk = 0.0, st = 0.0, skk = 0.0, skt = 0.0;
  const auto m = static_cast<double>(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    const auto k = static_cast<double>(idx[i]);
    sk += k;
    st += t[i];
    skk += k * k;
    skt += k * t[i];
  }
  const double ts = (m * skt - sk * st) / (m * skk - sk * sk);
  const double t0 = (st - ts * sk) / m;
  // Onto the grid t0 + k Ts: a missing point holds u (the valve keeps its last command) and
  // interpolates y.
  IoRecord r;
  r.ts_s = ts;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double off = (t[i] - (t0 + static_cast<double>(idx[i]) * ts)) / ts;
    if (std::abs(off) > kOffGrid)
      throw std::invalid_argument("the row at " + time_name + " = " + format_number(t[i]) + " is " +
                        format_number(std::abs(off)) + " samples off the grid of Ts = " + format_number(ts) + " s");
    const auto kr = static_cast<double>(idx[i]);
    while (!r.t.empty() && static_cast<double>(r.t.size()) < kr) {
      // Each filled point moves 1/(points left + 1) of the way to this row's y: a straight line.
      const double w = 1.0 / (kr - static_cast<double>(r.t.size()) + 1.0);
      r.t.push_back(t0 + static_cast<double>(r.t.size()) * ts);
      r.u.push_back(r.u.back());
      r.y.push_back(r.y.back() + (y[i] - r.y.back()) * w);
      ++r.filled;
    }
    r.t.push_back(t[i]);
    r.u.push_back(u[i]);
    r.y.push_back(y[i]);
  }
  if (static_cast<double>(r.filled) > kMaxFilledShare * static_cast<double>(r.t.size()))
    throw std::invalid_argument(std::to_string(r.filled) + " of " + std::to_string(r.t.size()) +
                      " grid points have no row (more than 1 %): not an equally sampled record");
  return r;
}

bool Identification::ok() const { return fit.status == FitStatus::Converged || fit.status == FitStatus::MaxIterations; }

Identification identify(const IoRecord& rec, const IdentifyOptions& opt) {
  Identification id;
  FitSettings fs = opt.fit;
  if (opt.relay) {
    fs.operating_u = opt.relay->u0;  // the record may begin on one of the relay's sides
    // The relations from the experiment's part (after a warm-up of the loop's own record).
    const double at = std::isfinite(fs.fit_from_s) && rec.ts_s > 0.0 ? std::round(fs.fit_from_s / rec.ts_s) : 0.0;
    const std::size_t from = at <= 0.0 ? 0 : at >= static_cast<double>(rec.u.size()) ? rec.u.size()
                                                                                   : static_cast<std::size_t>(at);
    id.relay = estimate_relay(std::span<const double>(rec.u).subspan(from), std::span<const double>(rec.y).subspan(from),
                              rec.ts_s, *opt.relay);
    if (id.relay->status == RelayStatus::Ok)
      fs.initial = InitialModel{id.relay->gain, id.relay->time_constant_s, id.relay->dead_time_s};
  }
  id.fit = fit_model(rec.u, rec.y, rec.ts_s, fs);
  if (id.relay && id.relay->status == RelayStatus::Ok) {
    const auto off = [](double a, double b) { return std::abs(a - b) > kRelayDisagreement * std::abs(b); };
    id.relay_disagrees = off(id.relay->time_constant_s, id.fit.time_constant.value) ||
                         off(id.relay->dead_time_s, id.fit.dead_time.value) || off(id.relay->gain, id.fit.gain.value);
  }
  return id;
}

std::string Identification::report() const {
  std::string s = fit.report();
  if (relay) {
    s += relay->report() + "\n";
    if (relay_disagrees)
      s += "warning: the relay's relations and the fit differ by more than 10 %: the axis is not a FOPDT "
           "(valve dynamics, friction, a load-dependent gain); repeat at another amplitude\n";
  }
  if (fit.status == FitStatus::Converged || fit.status == FitStatus::MaxIterations)
    s += fit.yaml() + "\n";
  if (!fit.residuals_white())
    s += "warning: the residuals are coloured: the model misses dynamics or a disturbance (σ allows for their "
         "correlation; look at the plot, and repeat the experiment with a larger excitation if the fit is poor)\n";
  return s;
}

}  // namespace pdr::analysis
