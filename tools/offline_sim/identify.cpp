#include "offline_sim/identify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

#include "common/format.hpp"
#include "offline_sim/plot.hpp"

namespace pdr::sim {

namespace {

constexpr double kOffGrid = 0.25;         ///< a row further than this share of Ts from its grid point is refused
constexpr double kMaxFilledShare = 0.01;  ///< at most this share of grid points may lack a row
constexpr double kRelayDisagreement = 0.10;

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

IoRecord read_record(const std::string& path, const RecordColumns& cols) {
  std::ifstream in(path);
  if (!in) throw RecordError(path + ": cannot open the record");
  std::string line;
  if (!std::getline(in, line)) throw RecordError(path + ": empty record");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const std::vector<std::string> header = split(line);
  const auto column = [&](const std::string& name, const char* option) -> std::size_t {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    std::string names;
    for (const std::string& h : header) names += (names.empty() ? "" : ", ") + h;
    throw RecordError(path + ":1: no column '" + name + "' (" + option + "; the header has " + names + ")");
  };
  const std::size_t ct = column(cols.time, "--time"), cu = column(cols.input, "--input"),
                    cy = column(cols.output, "--output");
  std::vector<double> t, u, y;
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line);
    if (cells.size() != header.size())
      throw RecordError(path + ":" + std::to_string(lineno) + ": " + std::to_string(cells.size()) +
                        " cells, the header has " + std::to_string(header.size()));
    const auto num = [&](std::size_t c) {
      char* end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      if (end == cells[c].c_str() || *end != '\0' || !std::isfinite(v))
        throw RecordError(path + ":" + std::to_string(lineno) + ": " + header[c] + " = '" + cells[c] +
                          "' is not a finite number");
      return v;
    };
    const double tv = num(ct);
    if (!t.empty() && !(tv > t.back()))
      throw RecordError(path + ":" + std::to_string(lineno) + ": " + cols.time + " does not increase");
    if (tv < cols.from_s || tv > cols.to_s) continue;
    t.push_back(tv);
    u.push_back(num(cu));
    y.push_back(num(cy));
  }
  if (t.size() < 20) throw RecordError(path + ": " + std::to_string(t.size()) + " rows in the chosen stretch (at least 20)");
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
      throw RecordError(path + ": the row at " + cols.time + " = " + format_number(t[i]) + " is " +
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
      throw RecordError(path + ": the row at " + cols.time + " = " + format_number(t[i]) + " is " +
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
    throw RecordError(path + ": " + std::to_string(r.filled) + " of " + std::to_string(r.t.size()) +
                      " grid points have no row (more than 1 %): not an equally sampled record");
  return r;
}

Identification identify(const IoRecord& rec, const IdentifyOptions& opt) {
  Identification id;
  analysis::FitSettings fs = opt.fit;
  if (opt.relay) {
    fs.operating_u = opt.relay->u0;  // the record may begin on one of the relay's sides
    id.relay = analysis::estimate_relay(rec.u, rec.y, rec.ts_s, *opt.relay);
    if (id.relay->status == analysis::RelayStatus::Ok)
      fs.initial = analysis::InitialModel{id.relay->gain, id.relay->time_constant_s, id.relay->dead_time_s};
  }
  id.fit = analysis::fit_model(rec.u, rec.y, rec.ts_s, fs);
  if (id.relay && id.relay->status == analysis::RelayStatus::Ok) {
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
  if (fit.status == analysis::FitStatus::Converged || fit.status == analysis::FitStatus::MaxIterations)
    s += fit.yaml() + "\n";
  if (!fit.residuals_white())
    s += "warning: the residuals are coloured: σ is too small, and --tune's box with it\n";
  return s;
}

void write_identification_plot(const std::string& png, const std::string& title, const IoRecord& rec,
                               const Identification& id) {
  std::string text;
  const std::size_t stride = (rec.t.size() + kMaxPlotPoints - 1) / kMaxPlotPoints;
  for (std::size_t i = 0; i < rec.t.size(); i += stride) {
    append_number(text, rec.t[i]);
    text += ' ';
    append_number(text, rec.y[i]);
    text += ' ';
    append_number(text, i < id.fit.y_fit.size() ? id.fit.y_fit[i] : rec.y[i]);
    text += ' ';
    append_number(text, rec.u[i]);
    text += '\n';
  }
  const auto q = [](const std::string& s) { return gp_quote(s); };
  const std::string model = id.fit.model().to_string() + ", fit " + format_number(id.fit.nrmse_percent) + " %";
  std::string body = "set multiplot layout 2,1 title " + q(title + ": " + model) + "\n";
  body += std::string("set ylabel 'y'\nunset xlabel\nplot ") + kPlotData +
          " using 1:2 with lines lw 1.0 lc rgb '#1f77b4' title 'measured y', " + kPlotData +
          " using 1:3 with lines lw 1.6 lc rgb '#d62728' title 'fitted model'\n";
  body += std::string("set ylabel 'u'\nset xlabel 't (s)'\nplot ") + kPlotData +
          " using 1:4 with lines lw 1.0 lc rgb '#000000' title 'u'\nunset multiplot\n";
  run_gnuplot(png, body, text);
}

}  // namespace pdr::sim
