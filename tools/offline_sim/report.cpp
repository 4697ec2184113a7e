#include "offline_sim/report.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <stdexcept>

namespace pdr::sim {

namespace {

// printf %.*f and %.*g without a non-literal format string.
std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string general(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string g6(double v) { return general(v, 6); }

std::string pad(std::string s, std::size_t width, bool left = false) {
  if (s.size() >= width) return s;
  return left ? s + std::string(width - s.size(), ' ') : std::string(width - s.size(), ' ') + s;
}

const RunResult* find_astrom(const std::vector<RunResult>& runs) {
  for (const RunResult& r : runs)
    if (r.kind == control::ControllerKind::Astrom && !r.refused) return &r;
  return nullptr;
}

std::string describe_disturbance(const plant::Disturbance::Params& d) {
  std::string s;
  for (const auto& h : d.harmonics) {
    if (!s.empty()) s += " + ";
    s += g6(h.amplitude) + " sin(2pi " + g6(h.frequency_hz) + " t" +
         (h.phase_rad != 0.0 ? " + " + g6(h.phase_rad) : std::string()) + ")";
  }
  for (const auto& st : d.steps) {
    if (!s.empty()) s += " + ";
    s += g6(st.value) + " step at " + g6(st.at_s) + " s";
  }
  if (d.noise.rms > 0.0) {
    if (!s.empty()) s += " + ";
    s += "noise (rms " + g6(d.noise.rms) + ", f_b " + g6(d.noise.bandwidth_hz) + " Hz, seed " +
         std::to_string(d.noise.seed) + ")";
  }
  return s.empty() ? "none" : s;
}

// Shortest text that reads back to the same double; null for NaN/inf (not JSON numbers).
void append_json_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, res.ptr);
}

void append_csv_number(std::string& out, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 10);
  out.append(buf, res.ptr);
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error("cannot open " + path + " for writing");
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
}

}  // namespace

void print_header(std::ostream& os, const config::Scenario& sc, const std::vector<RunResult>& runs) {
  os << "scenario   " << sc.name << "  (" << sc.path << ")\n";
  if (!sc.description.empty()) os << "           " << sc.description << "\n";
  for (const std::string& o : sc.overrides) os << "  --set    " << o << "\n";
  os << "plant      " << sc.plant.to_string() << "   (true plant, exact ZOH)\n";
  os << "model      " << sc.controller.model.to_string() << (sc.model_is_plant ? "   (= plant)" : "") << "\n";
  os << "Ts         " << g6(sc.ts_s()) << " s (" << g6(sc.sample_rate_hz) << " Hz), " << g6(sc.duration_s)
     << " s = " << sc.samples() << " samples\n";
  os << "r          ";
  for (std::size_t i = 0; i < sc.reference.size(); ++i)
    os << (i ? ", " : "") << g6(sc.reference[i].value) << " from " << g6(sc.reference[i].at_s) << " s";
  os << "\n";
  os << "d          " << describe_disturbance(sc.disturbance) << "   (at the plant input)\n";
  const control::Design& d = sc.controller;
  os << "tuning     lambda " << g6(d.lambda_s) << " s, beta " << g6(d.beta_s) << " s, phi " << g6(d.phi_s)
     << " s, tau " << g6(d.tau_s) << " s, sigma " << g6(d.sigma_or_default()) << " s, a " << g6(d.q_a) << ", b "
     << g6(d.q_b) << ", T_F " << g6(d.lowpass_time_constant_s) << " s";
  if (std::isfinite(d.limits.u_min) || std::isfinite(d.limits.u_max))
    os << ", u in [" << g6(d.limits.u_min) << ", " << g6(d.limits.u_max) << "]";
  if (std::isfinite(d.limits.rate_max_per_s)) os << ", |du/dt| <= " << g6(d.limits.rate_max_per_s) << "/s";
  os << "\n";
  os << "metrics    ISE/IAE/ITAE of r - y over [" << g6(sc.metrics.from_s) << ", " << g6(sc.metrics.to_s)
     << ") s; ripple over [" << g6(sc.metrics.steady_from_s) << ", " << g6(sc.duration_s) << ") s\n\n";

  // "adm|Δ|" is 7 bytes for 6 columns: pad it one wider.
  os << pad("controller", 13, true) << pad("Kp", 12) << pad("Ki", 12) << pad("tau_s", 9) << pad("sigma_s", 9)
     << pad("max|H|", 9) << pad("adm|Δ|", 10) << "  C(s)\n";
  for (const RunResult& r : runs) {
    os << pad(r.controller, 13, true);
    if (r.refused) {
      os << "refused: " << r.refusal << "\n";
      continue;
    }
    os << pad(general(r.summary.c_kp, 5), 12) << pad(general(r.summary.c_ki, 5), 12)
       << pad(std::isfinite(r.tau_s) ? g6(r.tau_s) : "-", 9) << pad(std::isfinite(r.sigma_s) ? g6(r.sigma_s) : "-", 9) << pad(r.has_certificate ? general(r.certificate.max_abs_h, 4) : "-", 9)
       << pad(r.has_certificate ? general(r.certificate.admissible_delta, 4) : "-", 9) << "  " << r.summary.c;
    if (!r.summary.c_rule.empty()) os << "   [" << r.summary.c_rule << "]";
    os << "\n";
  }
  os << "  (certificate, eq. 33 with the realized blocks: the loop stays stable for every stable multiplicative"
        " plant error Δ with |Δ(jω)| < adm|Δ| = 1/max|H|)\n\n";
}

void print_table(std::ostream& os, const std::vector<RunResult>& runs) {
  const RunResult* ref = find_astrom(runs);
  os << pad("controller", 13, true) << pad("ISE", 11) << pad("IAE", 11) << pad("ITAE", 11) << pad("ripple_rms", 12)
     << pad("ripple_hpp", 12) << pad("max|u|", 9);
  if (ref) os << " |" << pad("ISE/a", 8) << pad("IAE/a", 8) << pad("ITAE/a", 8) << pad("rms/a", 8) << pad("hpp/a", 8);
  os << "\n";
  for (const RunResult& r : runs) {
    os << pad(r.controller, 13, true);
    if (r.refused) {
      os << "refused: " << r.refusal << "\n";
      continue;
    }
    const Metrics& m = r.metrics;
    os << pad(fixed(m.ise, 4), 11) << pad(fixed(m.iae, 4), 11) << pad(fixed(m.itae, 4), 11)
       << pad(fixed(m.ripple_rms, 5), 12) << pad(fixed(m.ripple_halfpp, 5), 12) << pad(fixed(r.max_abs_u, 3), 9);
    if (ref) {
      const Metrics& a = ref->metrics;
      // A ratio to a vanishing reference (a ripple of 1e-9) says nothing; %.3g keeps large ones readable.
      auto ratio = [](double x, double y) {
        if (!(std::abs(y) > 1e-12)) return std::string("-");
        const double q = x / y;
        return q < 100.0 ? fixed(q, 3) : general(q, 3);
      };
      os << " |" << pad(ratio(m.ise, a.ise), 8) << pad(ratio(m.iae, a.iae), 8) << pad(ratio(m.itae, a.itae), 8)
         << pad(ratio(m.ripple_rms, a.ripple_rms), 8) << pad(ratio(m.ripple_halfpp, a.ripple_halfpp), 8);
    }
    if (r.saturated_samples > 0) os << "  (saturated " << r.saturated_samples << " samples)";
    os << "\n";
  }
  if (ref) os << "  (x/a: ratio to astrom, Åström's modified Smith predictor; paper's Table 1, proposed/astrom:"
                 " ISE 0.912, IAE 0.727, ITAE 0.485)\n";
  for (const RunResult& r : runs) {
    if (r.refused || !r.auto_tuned) continue;
    os << "retuner   " << pad(r.controller, 13, true) << "f0 " << (std::isfinite(r.f0_hz) ? g6(r.f0_hz) + " Hz" : "-")
       << ", tau " << (std::isfinite(r.tau_s) ? g6(r.tau_s) + " s" : "off") << ", retunes " << r.retunes
       << ", converged at " << (r.converged_at_s ? g6(*r.converged_at_s) + " s" : "never") << "\n";
    for (const analysis::RetuneEvent& e : r.events) {
      if (e.action == analysis::RetuneEvent::Action::Hold || e.action == analysis::RetuneEvent::Action::Collect) continue;
      os << "          " << pad(fixed(e.t_s, 1) + " s", 9) << "  " << pad(std::string(analysis::to_string(e.action)), 9, true)
         << " lines " << e.lines << ", f0 " << g6(e.f0_hz) << " Hz (sd " << general(e.f0_sd_hz, 2) << "), tau "
         << g6(e.tau_s) << " s, confidence " << fixed(e.confidence, 2) << ": " << e.detail << "\n";
    }
  }
}

void print_timing(std::ostream& os, const config::Scenario& sc, const std::vector<RunResult>& runs) {
  os << "timing    ";
  bool first = true;
  for (const RunResult& r : runs) {
    if (r.refused) continue;
    os << (first ? "" : ", ") << r.controller << " " << fixed(1e3 * r.loop_wall_s, 1) << " ms ("
       << fixed(r.loop_wall_s > 0.0 ? sc.duration_s / r.loop_wall_s : 0.0, 0) << "x real time; CPU "
       << fixed(1e3 * r.loop_cpu_s, 1) << " ms)";
    first = false;
  }
  os << " for " << g6(sc.duration_s) << " s simulated (sample loop only)\n";
}

void write_csv(const std::string& path, const std::vector<RunResult>& runs) {
  std::size_t with_trace = 0;
  for (const RunResult& r : runs) with_trace += (!r.refused && r.trace) ? 1 : 0;
  const bool label = with_trace > 1;
  std::string out;
  out += label ? "controller," : "";
  out += "t_s,r,y,u,d,e,u2,y_m,y_1,y_3,u_1,u_m,q,u_requested,r_minus_y,tau_s,saturated\n";
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error("cannot open " + path + " for writing");
  for (const RunResult& r : runs) {
    if (r.refused || !r.trace) continue;
    const Trace& t = *r.trace;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (label) out += r.controller + ",";
      for (double v : {t.t_s[i], t.r[i], t.y[i], t.u[i], t.d[i], t.e[i], t.u_2[i], t.y_m[i], t.y_1[i], t.y_3[i],
                       t.u_1[i], t.u_m[i], t.q[i], t.u_requested[i], t.r[i] - t.y[i], t.tau_s[i]}) {
        append_csv_number(out, v);
        out += ',';
      }
      out += t.saturated[i] ? "1\n" : "0\n";
      if (out.size() > (1u << 20)) {
        f.write(out.data(), static_cast<std::streamsize>(out.size()));
        out.clear();
      }
    }
  }
  f.write(out.data(), static_cast<std::streamsize>(out.size()));
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
}

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  out += '"';
  return out;
}

std::string to_json(const config::Scenario& sc, const std::vector<RunResult>& runs, bool as_list) {
  std::string out;
  auto key = [&](const char* k) {
    out += "\n    ";
    out += json_string(k);
    out += ": ";
  };
  auto num = [&](const char* k, double v, bool valid) {
    key(k);
    if (valid) append_json_number(out, v);
    else out += "null";
    out += ',';
  };
  auto str = [&](const char* k, const std::string& v, bool valid) {
    key(k);
    out += valid ? json_string(v) : "null";
    out += ',';
  };
  if (as_list) out += "[";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (!as_list && i > 0) break;
    const RunResult& r = runs[i];
    const bool ok = !r.refused;
    const bool cert = ok && r.has_certificate;
    out += i ? ",\n  {" : (as_list ? "\n  {" : "{");
    str("scenario", sc.name, true);
    str("controller", r.controller, true);
    key("refused");
    out += r.refused ? "true," : "false,";
    str("refusal", r.refusal, r.refused);
    num("ise", r.metrics.ise, ok);
    num("iae", r.metrics.iae, ok);
    num("itae", r.metrics.itae, ok);
    num("ripple_rms", r.metrics.ripple_rms, ok);
    num("ripple_halfpp", r.metrics.ripple_halfpp, ok);
    num("ripple_mean", r.metrics.ripple_mean, ok);
    num("tau_s", r.tau_s, ok);  // NaN (null) for kinds without e^{-τs}
    num("sigma_s", r.sigma_s, ok);
    num("max_abs_u", r.max_abs_u, ok);
    key("auto_tuned");
    out += r.auto_tuned ? "true," : "false,";
    if (r.auto_tuned) {
      num("f0_hz", r.f0_hz, ok && std::isfinite(r.f0_hz));
      num("retunes", static_cast<double>(r.retunes), ok);
      num("converged_at_s", r.converged_at_s.value_or(0.0), ok && r.converged_at_s.has_value());
      key("events");
      out += "[";
      for (std::size_t ev = 0; ev < r.events.size(); ++ev) {
        const analysis::RetuneEvent& e = r.events[ev];
        out += ev ? ",\n      {" : "\n      {";
        out += "\"t_s\": ";
        append_json_number(out, e.t_s);
        out += ", \"action\": " + json_string(analysis::to_string(e.action));
        out += ", \"lines\": " + std::to_string(e.lines) + ", \"f0_hz\": ";
        append_json_number(out, e.f0_hz);
        out += ", \"f0_sd_hz\": ";
        append_json_number(out, e.f0_sd_hz);
        out += ", \"tau_s\": ";
        append_json_number(out, e.tau_s);
        out += ", \"sigma_s\": ";
        append_json_number(out, e.sigma_s);
        out += ", \"confidence\": ";
        append_json_number(out, e.confidence);
        out += ", \"detail\": " + json_string(e.detail) + "}";
      }
      out += "],";
    }
    num("saturated_samples", static_cast<double>(r.saturated_samples), ok);
    num("samples", static_cast<double>(r.samples), ok);
    num("max_abs_h", r.certificate.max_abs_h, cert);
    num("omega_at_max_rad_s", r.certificate.omega_at_max_rad_s, cert);
    num("admissible_delta", r.certificate.admissible_delta, cert);
    str("model", sc.controller.model.to_string(), true);
    str("c", r.summary.c, ok);
    num("c_kp", r.summary.c_kp, ok);
    num("c_ki", r.summary.c_ki, ok);
    str("c_rule", r.summary.c_rule, ok && !r.summary.c_rule.empty());
    str("m", r.summary.m, ok && !r.summary.m.empty());
    str("inverse", r.summary.inverse, ok && !r.summary.inverse.empty());
    key("checks");
    out += "[";
    for (std::size_t j = 0; j < r.summary.checks.size(); ++j) out += (j ? ", " : "") + json_string(r.summary.checks[j]);
    out += "]\n  }";
  }
  if (as_list) out += "\n]";
  out += "\n";
  return out;
}

void write_json(const std::string& path, const config::Scenario& sc, const std::vector<RunResult>& runs,
                bool as_list) {
  write_file(path, to_json(sc, runs, as_list));
}

}  // namespace pdr::sim
