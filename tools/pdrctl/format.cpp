#include "pdrctl/format.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cstdarg>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>
#include <tuple>

#include "common/format.hpp"

namespace pdr::ctl {

namespace {

using nlohmann::json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- reading a daemon's JSON without trusting its shape ------------------------------------------

const json* member(const json& j, std::string_view key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

const json& object_or_empty(const json& j, std::string_view key) {
  static const json empty = json::object();
  const json* m = member(j, key);
  return m != nullptr && m->is_object() ? *m : empty;
}

std::optional<double> number(const json& j, std::string_view key) {
  const json* m = member(j, key);
  if (m == nullptr || !m->is_number()) return std::nullopt;
  return m->get<double>();
}

double number_or_nan(const json& j, std::string_view key) { return number(j, key).value_or(kNaN); }

std::string string_or(const json& j, std::string_view key, std::string fallback) {
  const json* m = member(j, key);
  return m != nullptr && m->is_string() ? m->get<std::string>() : std::move(fallback);
}

std::optional<bool> boolean(const json& j, std::string_view key) {
  const json* m = member(j, key);
  if (m == nullptr || !m->is_boolean()) return std::nullopt;
  return m->get<bool>();
}

/// An integer counter as text ("-" when absent).
std::string count(const json& j, std::string_view key) {
  const json* m = member(j, key);
  if (m == nullptr) return "-";
  if (m->is_number_unsigned()) return std::to_string(m->get<std::uint64_t>());
  if (m->is_number_integer()) return std::to_string(m->get<std::int64_t>());
  if (m->is_number()) return format_number(m->get<double>());
  return "-";
}

/// `%.6g` of a number member, "-" when absent or null.
std::string num(const json& j, std::string_view key) {
  const auto v = number(j, key);
  return v ? format_number(*v) : "-";
}

[[gnu::format(printf, 1, 2)]] std::string printf_text(const char* fmt, ...) {
  char buf[128];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  return buf;
}

// ---- Prometheus text exposition ------------------------------------------------------------------

std::string prom_value(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// A JSON value as a sample value: integers exactly, other numbers shortest round-trip, booleans
/// 1/0, anything else NaN.
std::string prom_value(const json* m) {
  if (m == nullptr) return "NaN";
  if (m->is_boolean()) return m->get<bool>() ? "1" : "0";
  if (m->is_number_unsigned()) return std::to_string(m->get<std::uint64_t>());
  if (m->is_number_integer()) return std::to_string(m->get<std::int64_t>());
  if (m->is_number()) return prom_value(m->get<double>());
  return "NaN";
}

std::string label_escape(std::string_view s) {
  std::string out;
  for (const char c : s) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

std::string help_escape(std::string_view s) {
  std::string out;
  for (const char c : s) {
    if (c == '\\') out += "\\\\";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

/// [a-zA-Z0-9_] of `s`, the rest as '_' (a counter pdrctl does not know yet, named after its key).
std::string metric_name_part(std::string_view s) {
  std::string out;
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    out += ok ? c : '_';
  }
  return out;
}

using Labels = std::vector<std::pair<std::string, std::string>>;

/// Families in the order first added; every sample of a family printed together after its HELP and
/// TYPE lines (the exposition format requires it).
class Exposition {
 public:
  void add(const std::string& name, const char* type, const std::string& help, const Labels& labels,
           const std::string& value) {
    auto it = index_.find(name);
    if (it == index_.end()) {
      it = index_.emplace(name, families_.size()).first;
      families_.push_back(Family{name, type, help, {}});
    }
    std::string s = name;
    if (!labels.empty()) {
      s += '{';
      for (std::size_t i = 0; i < labels.size(); ++i) {
        if (i > 0) s += ',';
        s += labels[i].first + "=\"" + label_escape(labels[i].second) + '"';
      }
      s += '}';
    }
    s += ' ';
    s += value;
    families_[it->second].samples.push_back(std::move(s));
  }
  void gauge(const std::string& name, const std::string& help, const std::string& value, const Labels& labels = {}) {
    add(name, "gauge", help, labels, value);
  }
  void counter(const std::string& name, const std::string& help, const std::string& value, const Labels& labels = {}) {
    add(name, "counter", help, labels, value);
  }
  std::string text() const {
    std::string out;
    for (const Family& f : families_) {
      if (f.samples.empty()) continue;
      out += "# HELP " + f.name + " " + help_escape(f.help) + "\n";
      out += "# TYPE " + f.name + " " + f.type + "\n";
      for (const std::string& s : f.samples) out += s + "\n";
    }
    return out;
  }

 private:
  struct Family {
    std::string name, type, help;
    std::vector<std::string> samples;
  };
  std::vector<Family> families_;
  std::map<std::string, std::size_t> index_;
};

/// "1m" for 60 s, "30s" for 30 s: the label of a latency window.
std::string window_label(double s) {
  if (!(s > 0.0) || !std::isfinite(s)) return "window";
  if (std::fmod(s, 60.0) == 0.0) return format_number(s / 60.0) + "m";
  return format_number(s) + "s";
}

struct CounterName {
  const char* key;
  const char* metric;
  const char* help;
};
constexpr CounterName kCounters[] = {
    {"cycles", "pdr_cycles_total", "Control cycles run."},
    {"overruns", "pdr_overruns_total", "Wake-ups so late that at least one cycle was skipped."},
    {"skipped", "pdr_skipped_cycles_total", "Cycles (grid points) skipped by the overrun policy."},
    {"exec_over_period", "pdr_exec_over_period_total", "Cycles whose work took longer than the period."},
    {"safe_cycles", "pdr_safe_cycles_total", "Cycles that sent the valve's safe command."},
    {"disabled_cycles", "pdr_disabled_cycles_total", "Cycles with the safe command because the axis was disabled."},
    {"encoder_frames", "pdr_encoder_frames_total", "Valid encoder frames."},
    {"encoder_rejected", "pdr_encoder_rejected_total", "Frames on the encoder id rejected by the codec."},
    {"setpoint_frames", "pdr_setpoint_frames_total", "Valid set-point frames (reference source can)."},
    {"setpoint_rejected", "pdr_setpoint_rejected_total", "Frames on the set-point id rejected (codec or range)."},
    {"setpoint_ignored", "pdr_setpoint_ignored_total", "Valid set-point frames ignored while SetpointStale was latched."},
    {"foreign_frames", "pdr_foreign_frames_total", "Frames with an id pdrd does not use."},
    {"error_frames", "pdr_error_frames_total", "CAN error frames."},
    {"rx_faults", "pdr_rx_faults_total", "Receive faults (link down, no device, I/O error)."},
    {"kernel_dropped", "pdr_kernel_dropped_frames_total", "Frames the kernel dropped before pdrd read them."},
    {"valve_sent", "pdr_valve_frames_sent_total", "Valve frames queued."},
    {"sync_sent", "pdr_sync_frames_sent_total", "SYNC frames queued."},
    {"tx_faults", "pdr_tx_faults_total", "Send faults."},
    {"records_dropped", "pdr_records_dropped_total", "Cycle records that did not fit the telemetry ring."},
    {"events_dropped", "pdr_events_dropped_total", "Events that did not fit the telemetry ring."},
    {"commands_applied", "pdr_commands_applied_total", "Operator commands the loop applied."},
    {"commands_refused", "pdr_commands_refused_total", "Operator commands the loop refused."},
};

}  // namespace

std::string fault_names(std::uint32_t bits) {
  if (bits == 0) return "none";
  std::string out;
  for (unsigned i = 0; i < 32; ++i) {
    if ((bits & (std::uint32_t{1} << i)) == 0) continue;
    if (!out.empty()) out += ',';
    out += i < kFaultNames.size() ? std::string(kFaultNames[i]) : "bit" + std::to_string(i);
  }
  return out;
}

Record parse_record(const json& rec) {
  if (!rec.is_object()) throw std::invalid_argument(std::string("record is a JSON ") + rec.type_name() + ", not an object");
  const auto real = [&rec](const char* key) {
    const auto it = rec.find(key);
    if (it == rec.end()) throw std::invalid_argument(std::string("record has no \"") + key + "\"");
    if (it->is_null()) return kNaN;  // pdrd sends NaN and ±inf as null
    if (!it->is_number()) throw std::invalid_argument(std::string("record's \"") + key + "\" is not a number: " + it->dump());
    return it->get<double>();
  };
  const auto bits = [&rec](const char* key) {
    const auto it = rec.find(key);
    if (it == rec.end()) throw std::invalid_argument(std::string("record has no \"") + key + "\"");
    if (!it->is_number_unsigned() || it->get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max())
      throw std::invalid_argument(std::string("record's \"") + key + "\" is not a 32-bit unsigned integer: " + it->dump());
    return static_cast<std::uint32_t>(it->get<std::uint64_t>());
  };
  Record r;
  r.t_s = real("t_s");
  r.r = real("r");
  r.y = real("y");
  r.u = real("u");
  r.spool_percent = real("spool_percent");
  r.e = real("e");
  r.y_3 = real("y_3");
  r.u_2 = real("u_2");
  r.tau_s = real("tau_s");
  r.faults = bits("faults");
  r.flags = bits("flags");
  r.wake_latency_us = real("wake_latency_us");
  r.exec_us = real("exec_us");
  return r;
}

std::string csv_row(const Record& r) {
  char buf[512];
  const int n = std::snprintf(buf, sizeof buf, "%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f\n", r.t_s,
                              r.r, r.y, r.u, r.spool_percent, r.e, r.y_3, r.u_2, r.tau_s, r.faults, r.flags,
                              r.wake_latency_us, r.exec_us);
  if (n > 0 && static_cast<std::size_t>(n) < sizeof buf) return std::string(buf, static_cast<std::size_t>(n));
  // %.6f of a huge t_s or %.4f of a huge spool %: longer than the buffer.
  std::string s(static_cast<std::size_t>(n) + 1, '\0');
  std::snprintf(s.data(), s.size(), "%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f\n", r.t_s, r.r, r.y,
                r.u, r.spool_percent, r.e, r.y_3, r.u_2, r.tau_s, r.faults, r.flags, r.wake_latency_us, r.exec_us);
  s.pop_back();
  return s;
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0.0) return "-";
  if (s < 60.0) return printf_text("%.1fs", s);
  auto total = static_cast<std::uint64_t>(s);
  const std::uint64_t d = total / 86400, h = total / 3600 % 24, m = total / 60 % 60, sec = total % 60;
  char buf[64];
  if (d > 0) std::snprintf(buf, sizeof buf, "%llud %02lluh %02llum %02llus", static_cast<unsigned long long>(d),
                           static_cast<unsigned long long>(h), static_cast<unsigned long long>(m),
                           static_cast<unsigned long long>(sec));
  else if (h > 0) std::snprintf(buf, sizeof buf, "%lluh %02llum %02llus", static_cast<unsigned long long>(h),
                                static_cast<unsigned long long>(m), static_cast<unsigned long long>(sec));
  else std::snprintf(buf, sizeof buf, "%llum %02llus", static_cast<unsigned long long>(m),
                     static_cast<unsigned long long>(sec));
  return buf;
}

std::string progress_bar(double fraction, int width) {
  if (!std::isfinite(fraction)) fraction = 0.0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  width = std::max(width, 1);
  const int filled = static_cast<int>(std::lround(fraction * width));
  return "[" + std::string(static_cast<std::size_t>(filled), '#') + std::string(static_cast<std::size_t>(width - filled), '-') + "]";
}

std::string identification_line(const json& id) {
  const json* st = member(id, "state");
  if (st == nullptr || !st->is_string() || st->get<std::string>() == "idle") return "";  // idle, or an older pdrd
  const std::string state = st->get<std::string>();
  std::string s = "identify   #" + count(id, "serial") + " " + string_or(id, "kind", "-") + " (" +
                  string_or(id, "model", "-") + "): " + state;
  if (state == "running" || state == "queued") {
    s += ", " + string_or(id, "phase", "-") + " " + printf_text("%.1f", number_or_nan(id, "elapsed_s")) + " s, " +
         printf_text("%.1f", number_or_nan(id, "remaining_s")) + " s left " +
         progress_bar(number_or_nan(id, "progress"), 20) + " " +
         printf_text("%.0f", 100.0 * number(id, "progress").value_or(0.0)) + " %";
    if (const auto sw = number(id, "switches")) s += ", " + count(id, "switches") + " switches";
  }
  if (const auto u0 = number(id, "u0")) s += "; u0 " + format_number(*u0) + ", y0 " + num(id, "y0");
  if (const json* r = member(id, "reason"); r != nullptr && r->is_string()) s += "; " + r->get<std::string>();
  return s + "\n";
}

std::string identification_text(const json& id) {
  std::string s = identification_line(id);
  if (s.empty()) return "identify   none since pdrd started\n";  // (or a pdrd without identification)
  const json& m = object_or_empty(id, "model_fit");
  if (m.empty()) return s;
  const auto param = [&m](const char* key, const char* name, const char* unit) {
    const json& p = object_or_empty(m, key);
    if (p.empty()) return std::string();
    return std::string("           ") + name + " = " + num(p, "value") + " ± " + num(p, "sigma") + unit + "\n";
  };
  s += "model      " + string_or(m, "kind", "-") + " from " + count(id, "samples") + " samples at Ts " + num(id, "ts_s") +
       " s (" + count(id, "filled") + " filled)\n";
  s += param("gain", "K", "") + param("time_constant_s", "T", " s") + param("dead_time_s", "L", " s");
  const json& f = object_or_empty(id, "fit");
  const auto white = boolean(f, "residuals_white");
  s += "fit        " + string_or(f, "status", "-") + " after " + count(f, "iterations") + " iterations, NRMSE " +
       printf_text("%.2f", number_or_nan(f, "nrmse_percent")) + " %, residual rms " + num(f, "residual_rms") +
       ", Ljung-Box Q " + printf_text("%.1f", number_or_nan(f, "ljung_box_q")) +
       (white.value_or(false) ? std::string(" (white)")
                              : " (coloured: sigma " + printf_text("%.1f", number_or_nan(f, "sigma_factor")) +
                                    "x the white value)") +
       "\n";
  if (const auto w = number(f, "warmup_s"); w && *w > 0.0)
    s += "warm-up    " + num(f, "warmup_s") + " s of the loop's own cycles before the experiment\n";
  if (const json* ls = member(id, "lines"); ls != nullptr && ls->is_array()) {
    for (const json& l : *ls)
      if (l.is_object())
        s += "line       " + num(l, "frequency_hz") + " ± " + num(l, "frequency_sigma_hz") + " Hz, amplitude " +
             num(l, "amplitude") +
             (boolean(l, "found").value_or(false) ? " (found in the residual, fitted with the model)\n"
                                                  : " (given, fitted with the model)\n");
  }
  if (const json* r = member(id, "relay"); r != nullptr && r->is_object()) {
    s += "relay      " + string_or(*r, "status", "-") + ", " + count(*r, "cycles") + " cycles of " + num(*r, "period_s") +
         " s: K " + num(*r, "gain") + ", T " + num(*r, "time_constant_s") + " s, L " + num(*r, "dead_time_s") + " s" +
         (boolean(*r, "disagrees").value_or(false) ? " (DISAGREES with the fit by more than 10 %)" : "") + "\n";
  }
  const json& l = object_or_empty(id, "lambda");
  if (!l.empty()) {
    if (boolean(l, "found").value_or(false))
      s += "lambda     " + num(l, "lambda_s") + " s: the smallest whose certificate covers ±3σ with margin " +
           num(l, "margin") + " (worst |Δ H| " + num(l, "worst") + ")\n";
    else
      s += "lambda     none on the grid covers ±3σ with margin " + num(l, "margin") + ": repeat the experiment with more excitation\n";
  }
  if (const json* p = member(id, "record_path"); p != nullptr && p->is_string()) s += "record     " + p->get<std::string>() + "\n";
  if (const json* p = member(id, "model_path"); p != nullptr && p->is_string()) s += "model file " + p->get<std::string>() + "\n";
  if (const json* p = member(id, "offline_command"); p != nullptr && p->is_string())
    s += "offline    " + p->get<std::string>() + "\n";
  if (const json* y = member(id, "yaml"); y != nullptr && y->is_string()) s += y->get<std::string>() + "\n";
  return s;
}

std::string retuner_text(const json& rt) {
  if (!rt.is_object()) return "retuner    none (it runs with a U2 path and controller.tau_s: auto)\n";
  std::string s = "retuner    " + string_or(rt, "state", "-") + ", f0 " + num(rt, "f0_hz") + " Hz, τ " +
                  num(rt, "tau_s") + " s, " + count(rt, "retunes") + " retunes";
  const json& est = object_or_empty(rt, "last_estimate");
  if (const auto f0 = number(est, "f0_hz"); f0 && *f0 == 0.0) {  // pdrd's "none yet": zeros, not nulls
    s += "; no estimate yet";
  } else if (!est.empty()) {
    s += "; last estimate f0 " + num(est, "f0_hz") + " ± " + num(est, "f0_sd_hz") + " Hz, τ " + num(est, "tau_s") + " s";
  }
  s += "\n";
  const json* d = member(rt, "last_decision");
  if (d != nullptr && d->is_object()) {
    s += "           last decision at t = " + num(*d, "t_s") + " s: " + string_or(*d, "action", "-") + " (f0 " +
         num(*d, "f0_hz") + " Hz, τ " + num(*d, "tau_s") + " s, confidence " + num(*d, "confidence") + ")";
    const std::string detail = string_or(*d, "detail", "");
    if (!detail.empty()) s += ": " + detail;
    s += "\n";
  } else {
    s += "           no decision yet\n";
  }
  return s;
}

std::string status_text(const json& st) {
  std::string s;
  // Who and how long.
  const json* clients = member(st, "clients");
  s += "pdrd       " + string_or(st, "state", "-") + "; controller " + string_or(st, "controller", "-") + " at " +
       num(st, "rate_hz") + " Hz, bus " + string_or(st, "bus", "-") + "; up " +
       format_duration(number_or_nan(st, "uptime_s")) + " (loop time " +
       (number(st, "t_s") ? printf_text("%.3f", *number(st, "t_s")) : std::string("-")) + " s)";
  if (clients != nullptr && clients->is_number()) s += "; " + count(st, "clients") + " control client(s)";
  s += "\n";
  // The signals.
  const json* rt = member(st, "retuner");
  const std::string f0 = rt != nullptr && rt->is_object() ? num(*rt, "f0_hz") : "-";
  const json* tau = member(st, "tau_s");
  const std::string tau_text = tau == nullptr || tau->is_null() ? "off" : num(st, "tau_s") + " s";
  s += "signals    r " + num(st, "r") + "  y " + num(st, "y") + "  e " + num(st, "e") + "  u " + num(st, "u") +
       " (spool " + (number(st, "spool_percent") ? printf_text("%.2f", *number(st, "spool_percent")) : "-") +
       " %)  u_2 " + num(st, "u_2") + "  τ " + tau_text + "  f0 " + f0 + " Hz\n";
  // The reference.
  const json& ref = object_or_empty(st, "reference");
  s += "reference  source " + string_or(ref, "source", "-") + ", target " + num(ref, "target") + ", rate limit " +
       num(ref, "rate_limit_per_s") + " /s, accel limit " + num(ref, "accel_limit_per_s2") + " /s², range [" +
       num(ref, "min") + ", " + num(ref, "max") + "]; ";
  const auto enabled = [&ref](const char* key, const char* who) {
    const auto b = boolean(ref, key);
    return std::string(who) + (b ? (*b ? " enabled" : " DISABLED") : " -");
  };
  s += enabled("operator_enabled", "operator") + ", " + enabled("plc_enabled", "PLC");
  if (const auto seen = boolean(ref, "plc_seen")) s += *seen ? ", PLC frames seen" : ", no PLC frame seen yet";
  s += "\n";
  // Faults.
  const json* faults = member(st, "faults");
  const double now = number_or_nan(st, "t_s");
  if (faults == nullptr || !faults->is_array() || faults->empty()) {
    s += "faults     none latched, none raised since start\n";
  } else {
    bool first = true;
    for (const json& f : *faults) {
      s += first ? "faults     " : "           ";
      first = false;
      char name[64];
      std::snprintf(name, sizeof name, "%-17s", string_or(f, "name", "?").c_str());
      s += name;
      const auto latched = boolean(f, "latched");
      const auto safe = boolean(f, "safe_state");
      s += latched.value_or(false) ? (safe.value_or(false) ? "LATCHED (valve in safe state)" : "LATCHED") : "cleared";
      const std::string raised = count(f, "raised");
      s += ", raised " + (raised == "1" ? std::string("once") : raised + " times");
      if (const auto last = number(f, "last_raised_s")) {
        s += ", last at t = " + printf_text("%.3f", *last) + " s";
        if (std::isfinite(now) && now >= *last) s += " (" + format_duration(now - *last) + " ago)";
      }
      s += "\n";
    }
  }
  s += retuner_text(rt != nullptr ? *rt : json());
  s += identification_line(object_or_empty(st, "identification"));
  // Latency.
  const json& lat = object_or_empty(st, "latency");
  const std::string win = number(lat, "window_s") ? "last " + num(lat, "window_s") + " s" : "last window";
  s += "latency    µs                        samples       p50       p99     p99.9       max\n";
  const auto row = [&s, &lat](const char* key, const std::string& title) {
    const json& p = object_or_empty(lat, key);
    char buf[160];
    const auto us = [&p](const char* k) {
      const auto v = number(p, k);
      return v ? printf_text("%9.1f", *v) : std::string("        -");
    };
    std::snprintf(buf, sizeof buf, "           %-24s%10s %s %s %s %s\n", title.c_str(), count(p, "samples").c_str(),
                  us("p50_us").c_str(), us("p99_us").c_str(), us("p999_us").c_str(), us("max_us").c_str());
    s += buf;
  };
  row("wake_last_window", "wake-up, " + win);
  row("exec_last_window", "execution, " + win);
  row("wake_since_start", "wake-up, since start");
  row("exec_since_start", "execution, since start");
  // Counters.
  const json& c = object_or_empty(st, "counters");
  s += "cycles     " + count(c, "cycles") + " run, " + count(c, "overruns") + " overruns (" + count(c, "skipped") +
       " skipped), " + count(c, "exec_over_period") + " over the period; " + count(c, "safe_cycles") + " safe, " +
       count(c, "disabled_cycles") + " disabled\n";
  const auto reasons = [&c](const char* key) {
    const json& r = object_or_empty(c, key);
    if (r.empty()) return std::string();
    std::string out = ": ";
    bool first = true;
    for (auto it = r.begin(); it != r.end(); ++it) {
      if (!first) out += ", ";
      first = false;
      out += it.key() + " " + (it->is_number() ? it->dump() : "-");
    }
    return out;
  };
  s += "frames     encoder " + count(c, "encoder_frames") + " (" + count(c, "encoder_rejected") + " rejected" +
       reasons("encoder_rejected_by_reason") + "), set-point " + count(c, "setpoint_frames") + " (" +
       count(c, "setpoint_rejected") + " rejected" + reasons("setpoint_rejected_by_reason") + ", " +
       count(c, "setpoint_ignored") + " ignored), valve " + count(c, "valve_sent") + " sent, SYNC " +
       count(c, "sync_sent") + " sent\n";
  s += "           foreign " + count(c, "foreign_frames") + ", error frames " + count(c, "error_frames") +
       ", rx faults " + count(c, "rx_faults") + ", tx faults " + count(c, "tx_faults") + ", kernel dropped " +
       count(c, "kernel_dropped") + "\n";
  s += "telemetry  records dropped " + count(c, "records_dropped") + ", events dropped " + count(c, "events_dropped") +
       "; operator commands applied " + count(c, "commands_applied") + ", refused " + count(c, "commands_refused");
  if (const json& lc = object_or_empty(st, "last_command"); !lc.empty()) {
    s += "; the last, #" + num(lc, "serial") + " " + string_or(lc, "cmd", "?");
    if (number(lc, "value")) s += " " + num(lc, "value");
    s += " " + string_or(lc, "outcome", "?");
    if (lc.contains("reason")) s += " (" + string_or(lc, "reason", "?") + ")";
    if (const auto t = number(lc, "t_s")) s += " at t = " + printf_text("%.3f", *t) + " s";
  }
  s += "\n";
  const auto stalled = boolean(st, "heartbeat_stalled");
  s += std::string("heartbeat  ") +
       (stalled ? (*stalled ? "STALLED: the RT loop's heartbeat stopped" : "ok") : "-") + "\n";
  // CANopen (canopen.enabled): each node's boot state and heartbeat, the valve's state and spool.
  if (const json& co = object_or_empty(st, "canopen"); !co.empty()) {
    s += "canopen    pdrd node " + num(co, "master_node_id") + ", heartbeat every " + num(co, "heartbeat_producer_ms") +
         " ms\n";
    if (const json* nodes = member(co, "nodes"); nodes != nullptr && nodes->is_array()) {
      for (const json& n : *nodes) {
        s += "           " + string_or(n, "name", "?") + " node " + num(n, "node_id") + " (" + string_or(n, "profile", "?") +
             ") " + string_or(n, "state", "?");
        const std::string state = string_or(n, "state", "");
        if (state == "booting") s += " (step " + num(n, "step") + "/" + num(n, "steps") + ")";
        s += "; " + count(n, "boots") + " boot(s)";
        if (const auto ms = number(n, "last_boot_ms")) s += ", the last in " + printf_text("%.0f", *ms) + " ms";
        if (const auto age = number(n, "heartbeat_age_s")) s += "; heartbeat " + printf_text("%.0f", 1e3 * *age) + " ms ago";
        if (const auto retry = number(n, "retry_in_s")) s += "; next try in " + printf_text("%.1f", *retry) + " s";
        s += "\n";
        if (n.contains("last_failure")) s += "             last failure: " + string_or(n, "last_failure", "?") + "\n";
        if (const json& e = object_or_empty(n, "last_emcy"); !e.empty()) {
          const auto code = number(e, "code");
          s += "             last EMCY: " + (code ? printf_text("0x%04X", static_cast<unsigned>(*code)) : std::string("?")) +
               " " + string_or(e, "text", "") + ", error register " + string_or(e, "error_register_text", "?");
          if (const auto ago = number(e, "ago_s")) s += ", " + printf_text("%.1f", *ago) + " s ago";
          s += "\n";
        }
      }
    }
    if (const json& v = object_or_empty(co, "valve"); !v.empty()) {
      const auto word = number(v, "status_word");
      s += "           valve " + string_or(v, "state", "?") + " (status word " +
           (word ? printf_text("0x%04X", static_cast<unsigned>(*word)) : std::string("-")) + "); spool set-point " +
           (number(v, "spool_set_point_percent") ? printf_text("%.2f", *number(v, "spool_set_point_percent")) : "-") +
           " %, actual " +
           (number(v, "spool_actual_percent") ? printf_text("%.2f", *number(v, "spool_actual_percent")) : "-") + " %\n";
    }
  }
  return s;
}

std::string metrics_text(const json& st) {
  Exposition x;
  const std::string controller = string_or(st, "controller", "");
  const std::string bus = string_or(st, "bus", "");
  x.gauge("pdr_info", "pdrd's controller and bus (value 1).", "1", {{"controller", controller}, {"bus", bus}});
  // State set: every known state, 1 for the current one.
  const std::string state = string_or(st, "state", "unknown");
  bool known = false;
  for (const std::string_view name : kStateNames) {
    known = known || name == state;
    x.gauge("pdr_state", "The axis state (1 for the current one).", name == state ? "1" : "0", {{"state", std::string(name)}});
  }
  if (!known) x.gauge("pdr_state", "The axis state (1 for the current one).", "1", {{"state", state}});
  x.gauge("pdr_loop_rate_hertz", "The control loop's rate.", prom_value(member(st, "rate_hz")));
  x.gauge("pdr_uptime_seconds", "Time since pdrd started.", prom_value(member(st, "uptime_s")));
  x.gauge("pdr_loop_time_seconds", "Loop time of the newest cycle record (cycle times the period).",
          prom_value(member(st, "t_s")));
  x.gauge("pdr_r", "Reference r of the newest cycle (plant-output units).", prom_value(member(st, "r")));
  x.gauge("pdr_y", "Measured output y of the newest cycle (plant-output units).", prom_value(member(st, "y")));
  x.gauge("pdr_u", "Command u sent in the newest cycle (controller units).", prom_value(member(st, "u")));
  x.gauge("pdr_spool_percent", "Command sent in the newest cycle, percent of the valve spool.",
          prom_value(member(st, "spool_percent")));
  x.gauge("pdr_e", "Observer error e of the newest cycle.", prom_value(member(st, "e")));
  x.gauge("pdr_u_2", "Periodic compensation u_2 of the newest cycle.", prom_value(member(st, "u_2")));
  x.gauge("pdr_tau_seconds", "The active tuning's delay tau (NaN: compensation off).", prom_value(member(st, "tau_s")));
  x.gauge("pdr_heartbeat_stalled", "1 when the RT loop's heartbeat stopped.", prom_value(member(st, "heartbeat_stalled")));
  x.gauge("pdr_control_clients", "Clients connected to the control socket.", prom_value(member(st, "clients")));

  // Reference.
  const json& ref = object_or_empty(st, "reference");
  x.gauge("pdr_reference_source_info", "Where the reference comes from (value 1).", "1",
          {{"source", string_or(ref, "source", "")}});
  x.gauge("pdr_reference_target", "r*, the reference before the profile (NaN: none yet).", prom_value(member(ref, "target")));
  x.gauge("pdr_reference_min", "Lower limit of the reference.", prom_value(member(ref, "min")));
  x.gauge("pdr_reference_max", "Upper limit of the reference.", prom_value(member(ref, "max")));
  x.gauge("pdr_operator_enabled", "1 when the operator's enable is on.", prom_value(member(ref, "operator_enabled")));
  x.gauge("pdr_plc_enabled", "1 when the PLC's enable bit is on.", prom_value(member(ref, "plc_enabled")));
  if (member(ref, "plc_seen") != nullptr)
    x.gauge("pdr_plc_seen", "1 once a valid set-point frame arrived (source can).", prom_value(member(ref, "plc_seen")));

  // Faults: every known fault, so that an alert on a missing series is never needed.
  std::vector<std::string> names(kFaultNames.begin(), kFaultNames.end());
  std::map<std::string, const json*> listed;
  if (const json* faults = member(st, "faults"); faults != nullptr && faults->is_array()) {
    for (const json& f : *faults) {
      const std::string name = string_or(f, "name", "");
      if (name.empty()) continue;
      listed[name] = &f;
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
    }
  }
  for (const std::string& name : names) {
    const auto it = listed.find(name);
    const json* f = it == listed.end() ? nullptr : it->second;
    x.gauge("pdr_fault_latched", "1 while the fault is latched.", f ? prom_value(member(*f, "latched")) : "0",
            {{"fault", name}});
  }
  for (const std::string& name : names) {
    const auto it = listed.find(name);
    const json* f = it == listed.end() ? nullptr : it->second;
    x.counter("pdr_fault_raised_total", "Times the fault was raised since start.",
              f ? prom_value(member(*f, "raised")) : "0", {{"fault", name}});
  }
  for (const std::string& name : names) {
    const auto it = listed.find(name);
    if (it == listed.end()) continue;
    const json* last = member(*it->second, "last_raised_s");
    if (last == nullptr || !last->is_number()) continue;
    x.gauge("pdr_fault_last_raised_seconds", "Loop time of the fault's newest raise.", prom_value(last), {{"fault", name}});
  }

  // Retuner.
  const json* rt = member(st, "retuner");
  if (rt != nullptr && rt->is_object()) {
    const std::string rstate = string_or(*rt, "state", "unknown");
    bool rknown = false;
    for (const char* name : {"off", "engaged", "frozen"}) {
      rknown = rknown || rstate == name;
      x.gauge("pdr_retuner_state", "The retuner's state (1 for the current one).", rstate == name ? "1" : "0",
              {{"state", name}});
    }
    if (!rknown) x.gauge("pdr_retuner_state", "The retuner's state (1 for the current one).", "1", {{"state", rstate}});
    x.gauge("pdr_retuner_f0_hertz", "Fundamental of the active estimate (NaN: none).", prom_value(member(*rt, "f0_hz")));
    x.gauge("pdr_retuner_tau_seconds", "tau of the retuner's active tuning (NaN: compensation off).",
            prom_value(member(*rt, "tau_s")));
    x.counter("pdr_retuner_retunes_total", "Retunes since start.", prom_value(member(*rt, "retunes")));
    const json& est = object_or_empty(*rt, "last_estimate");
    x.gauge("pdr_retuner_last_estimate_f0_hertz", "Fundamental of the newest analysis.", prom_value(member(est, "f0_hz")));
    x.gauge("pdr_retuner_last_estimate_f0_sd_hertz", "Standard deviation of that fundamental.",
            prom_value(member(est, "f0_sd_hz")));
    const json& dec = object_or_empty(*rt, "last_decision");
    if (!dec.empty())
      x.gauge("pdr_retuner_last_decision_confidence", "Confidence of the newest decision.",
              prom_value(member(dec, "confidence")), {{"action", string_or(dec, "action", "")}});
  }

  // Latency.
  const json& lat = object_or_empty(st, "latency");
  const std::string win = window_label(number_or_nan(lat, "window_s"));
  struct Series {
    const char* key;
    const char* metric;
    const char* what;
    std::string window;
  };
  const Series series[] = {
      {"wake_last_window", "pdr_wake_latency", "Wake-up latency of the RT loop", win},
      {"wake_since_start", "pdr_wake_latency", "Wake-up latency of the RT loop", "start"},
      {"exec_last_window", "pdr_exec_time", "Execution time of a cycle", win},
      {"exec_since_start", "pdr_exec_time", "Execution time of a cycle", "start"},
  };
  for (const Series& ser : series) {
    const json& p = object_or_empty(lat, ser.key);
    const std::string help = std::string(ser.what) + " (window: the last window_s of records, or since start).";
    const auto seconds = [&p](const char* key) {
      const auto v = number(p, key);
      return v ? prom_value(*v / 1e6) : std::string("NaN");
    };
    x.gauge(std::string(ser.metric) + "_seconds", help, seconds("p50_us"), {{"window", ser.window}, {"quantile", "0.5"}});
    x.gauge(std::string(ser.metric) + "_seconds", help, seconds("p99_us"), {{"window", ser.window}, {"quantile", "0.99"}});
    x.gauge(std::string(ser.metric) + "_seconds", help, seconds("p999_us"),
            {{"window", ser.window}, {"quantile", "0.999"}});
    x.gauge(std::string(ser.metric) + "_max_seconds", std::string(ser.what) + ", the largest in the window.",
            seconds("max_us"), {{"window", ser.window}});
    x.gauge(std::string(ser.metric) + "_samples", std::string(ser.what) + ", samples in the window.",
            prom_value(member(p, "samples")), {{"window", ser.window}});
  }

  // Counters: the known ones by name, any other numeric member after its key.
  const json& c = object_or_empty(st, "counters");
  for (const CounterName& n : kCounters)
    if (const json* v = member(c, n.key); v != nullptr) x.counter(n.metric, n.help, prom_value(v));
  for (const auto& [key, metric, help] :
       {std::tuple{"encoder_rejected_by_reason", "pdr_encoder_rejected_by_reason_total",
                   "Encoder frames rejected, by codec status."},
        std::tuple{"setpoint_rejected_by_reason", "pdr_setpoint_rejected_by_reason_total",
                   "Set-point frames rejected, by codec status."}}) {
    const json& r = object_or_empty(c, key);
    for (auto it = r.begin(); it != r.end(); ++it) x.counter(metric, help, prom_value(&*it), {{"reason", it.key()}});
  }
  for (auto it = c.begin(); it != c.end(); ++it) {
    if (!it->is_number()) continue;
    const bool named = std::any_of(std::begin(kCounters), std::end(kCounters),
                                   [&it](const CounterName& n) { return it.key() == n.key; });
    if (!named)
      x.counter("pdr_" + metric_name_part(it.key()) + "_total", "pdrd counter " + it.key() + ".", prom_value(&*it));
  }
  return x.text();
}

std::vector<std::string> plot(const std::vector<PlotSeries>& series, const PlotOptions& opt) {
  const int width = std::max(opt.width, 0), height = std::max(opt.height, 0);
  std::vector<std::string> lines(static_cast<std::size_t>(height), std::string(static_cast<std::size_t>(width), ' '));
  if (width < kPlotLabelWidth + 3 || height < 4 || !std::isfinite(opt.t0) || !std::isfinite(opt.t1) ||
      !(opt.t1 > opt.t0))
    return lines;
  const int w = width - kPlotLabelWidth - 1, h = height - 2;
  const auto visible = [&opt](double t, double v) { return t >= opt.t0 && t <= opt.t1 && std::isfinite(v); };

  // The value axis.
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const PlotSeries& s : series)
    for (const auto& [t, v] : s.points)
      if (visible(t, v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  if (opt.y_min) lo = *opt.y_min;
  if (opt.y_max) hi = *opt.y_max;
  const bool have_range = std::isfinite(lo) && std::isfinite(hi) && hi >= lo;
  if (have_range && !(hi > lo)) {
    const double d = std::max(std::abs(lo) * 1e-3, 1e-9);
    lo -= d;
    hi += d;
  }

  const auto label = [](double v) {
    std::string t = printf_text("%.4g", v);
    if (t.size() > static_cast<std::size_t>(kPlotLabelWidth)) t = printf_text("%.2g", v);
    return std::string(static_cast<std::size_t>(std::max(0, kPlotLabelWidth - static_cast<int>(t.size()))), ' ') + t;
  };
  for (int row = 0; row < h; ++row) {
    std::string& line = lines[static_cast<std::size_t>(row)];
    line[static_cast<std::size_t>(kPlotLabelWidth)] = '|';
    if (!have_range) continue;
    const int mid = (h - 1) / 2;
    std::string text;
    if (row == 0) text = label(hi);
    else if (row == h - 1) text = label(lo);
    else if (row == mid) text = label(hi - (hi - lo) * mid / (h - 1));
    line.replace(0, text.size(), text);
  }
  lines[static_cast<std::size_t>(h)].replace(static_cast<std::size_t>(kPlotLabelWidth), static_cast<std::size_t>(w + 1),
                                             "+" + std::string(static_cast<std::size_t>(w), '-'));
  std::string& axis = lines[static_cast<std::size_t>(h + 1)];
  const std::string l0 = opt.t0_label.empty() ? printf_text("%.4g", opt.t0) : opt.t0_label;
  const std::string l1 = opt.t1_label.empty() ? printf_text("%.4g", opt.t1) : opt.t1_label;
  const std::size_t first = static_cast<std::size_t>(kPlotLabelWidth + 1);
  axis.replace(first, std::min(l0.size(), axis.size() - first), l0.substr(0, axis.size() - first));
  if (l1.size() <= static_cast<std::size_t>(w)) axis.replace(axis.size() - l1.size(), l1.size(), l1);

  if (!have_range) return lines;
  for (const PlotSeries& s : series) {
    for (const auto& [t, v] : s.points) {
      if (!visible(t, v)) continue;
      const double c = std::round((t - opt.t0) / (opt.t1 - opt.t0) * (w - 1));
      const double vc = std::clamp(v, lo, hi);
      const double r = std::round((hi - vc) / (hi - lo) * (h - 1));
      const int col = std::clamp(static_cast<int>(c), 0, w - 1);
      const int row = std::clamp(static_cast<int>(r), 0, h - 1);
      lines[static_cast<std::size_t>(row)][static_cast<std::size_t>(kPlotLabelWidth + 1 + col)] = s.mark;
    }
  }
  return lines;
}

}  // namespace pdr::ctl
