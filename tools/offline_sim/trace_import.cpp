#include "offline_sim/trace_import.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <vector>

#include "offline_sim/metrics.hpp"

namespace pdr::sim {

namespace {

constexpr unsigned kSaturatedFlag = 1U << 2;   // runtime::kCycleSaturated
constexpr unsigned kControlledFlag = 1U << 4;  // runtime::kCycleControlled

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

}  // namespace

RunResult import_trace(const std::string& path, control::ControllerKind kind, const config::Scenario& sc) {
  std::ifstream in(path);
  if (!in) throw TraceError(path + ": cannot open the trace");
  std::string line;
  if (!std::getline(in, line)) throw TraceError(path + ": empty trace");
  const std::vector<std::string> header = split(line);
  auto column = [&](const std::string& name) -> std::size_t {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    throw TraceError(path + ":1: no column '" + name + "' (not a pdrd --trace file?)");
  };
  const std::size_t c_t = column("t_s"), c_r = column("r"), c_y = column("y"), c_u = column("u"), c_e = column("e"),
                    c_y3 = column("y_3"), c_u2 = column("u_2"), c_tau = column("tau_s"), c_flags = column("flags");
  const double ts = sc.ts_s();
  MetricsAccumulator acc({ts, sc.metrics.from_s, sc.metrics.to_s, sc.metrics.steady_from_s});
  RunResult res;
  res.kind = kind;
  res.controller = std::string(control::to_string(kind));
  Trace tr;
  std::size_t lineno = 1;
  double last_t = -std::numeric_limits<double>::infinity();
  bool controlled = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line);
    if (cells.size() != header.size())
      throw TraceError(path + ":" + std::to_string(lineno) + ": " + std::to_string(cells.size()) + " cells, the header has " +
                       std::to_string(header.size()));
    auto num = [&](std::size_t c) {
      char* end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      if (end == cells[c].c_str() || *end != '\0' || !std::isfinite(v))
        throw TraceError(path + ":" + std::to_string(lineno) + ": " + header[c] + " = '" + cells[c] + "' is not a finite number");
      return v;
    };
    const double t = num(c_t), r = num(c_r), y = num(c_y), u = num(c_u);
    if (!(t > last_t)) throw TraceError(path + ":" + std::to_string(lineno) + ": t_s does not increase");
    last_t = t;
    // pdrd stamps cycle i with t = (i + 1)·period (its first deadline is one period after the start),
    // and cycle i reads y sampled at i·period and commands the plant over [i, i + 1)·period: cycle i
    // is pdr-sim's sample i.
    // Beyond 2^53 samples no row is a cycle of a real run (and llround's result minus one overflowed:
    // found by fuzz_record_csv).
    if (!(std::abs(t / ts) < 0x1p53))
      throw TraceError(path + ":" + std::to_string(lineno) + ": t_s = " + cells[c_t] + " is beyond any run (more than 2^53 cycles)");
    const auto k = static_cast<std::int64_t>(std::llround(t / ts)) - 1;
    if (k < 0) throw TraceError(path + ":" + std::to_string(lineno) + ": t_s = " + cells[c_t] +
                                " is before pdrd's first cycle (t = one period)");
    acc.add(k, r - y);
    const double flags_value = num(c_flags);
    if (!(flags_value >= 0.0 && flags_value <= 4294967295.0) || flags_value != std::floor(flags_value))
      throw TraceError(path + ":" + std::to_string(lineno) + ": flags = '" + cells[c_flags] +
                       "' is not a flag word (an integer in [0, 2^32))");
    const auto flags = static_cast<unsigned>(flags_value);
    if (!controlled && (flags & kControlledFlag)) {
      controlled = true;
      res.hold_samples = static_cast<std::size_t>(std::max<std::int64_t>(0, k));
    }
    if (!controlled) res.hold_u = u;
    res.max_abs_u = std::max(res.max_abs_u, std::abs(u));
    res.saturated_samples += (flags & kSaturatedFlag) ? 1 : 0;
    ++res.samples;
    tr.t_s.push_back(t);
    tr.r.push_back(r);
    tr.y.push_back(y);
    tr.u.push_back(u);
    tr.e.push_back(num(c_e));
    tr.y_3.push_back(num(c_y3));
    tr.u_2.push_back(num(c_u2));
    const double tau = num(c_tau);
    tr.tau_s.push_back(tau > 0.0 ? tau : std::numeric_limits<double>::quiet_NaN());
    tr.saturated.push_back((flags & kSaturatedFlag) ? 1 : 0);
  }
  if (res.samples == 0) throw TraceError(path + ": no rows");
  if (!controlled) res.hold_samples = static_cast<std::size_t>(std::llround(last_t / ts));
  for (std::vector<double>* c : {&tr.d, &tr.y_m, &tr.y_1, &tr.u_1, &tr.u_m, &tr.q, &tr.u_requested})
    c->assign(tr.t_s.size(), std::numeric_limits<double>::quiet_NaN());
  res.tau_s = tr.tau_s.back();
  res.sigma_s = std::numeric_limits<double>::quiet_NaN();
  res.f0_hz = std::numeric_limits<double>::quiet_NaN();
  res.metrics = acc.result();
  res.trace = std::move(tr);
  return res;
}

}  // namespace pdr::sim
