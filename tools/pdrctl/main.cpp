// pdrctl: the command-line client of pdrd's control socket (newline-delimited JSON over a Unix
// stream socket; src/app/control_server.hpp, src/app/supervisor_control.cpp).
//
//   pdrctl [--socket PATH] [--json] [--timeout-s S] COMMAND [ARGS]
//
// Exit status: 0 ok; 1 pdrd refused the command (its code and message on stderr); 2 usage error
// (or a FILE that cannot be written); 3 cannot connect (no socket, permission denied, nobody
// listening); 4 protocol error or timeout (no reply within --timeout-s, a malformed reply, the
// connection lost). No exception leaves main().
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <functional>
#include <initializer_list>
#include <iostream>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/format.hpp"
#include "pdrctl/client.hpp"
#include "pdrctl/format.hpp"
#include "pdrctl/watch.hpp"

#ifndef PDRCTL_VERSION
#define PDRCTL_VERSION "unknown"
#endif

namespace {

using nlohmann::json;
using namespace pdr::ctl;
using pdr::format_number;

constexpr const char* kDefaultSocket = "/run/pdr/pdrd.sock";

constexpr std::string_view kUsage =
    "usage: pdrctl [--socket PATH] [--json] [--timeout-s S] COMMAND [ARGS]\n"
    "\n"
    "The client of pdrd's control socket.\n"
    "\n"
    "commands:\n"
    "  status                     state, signals, reference, faults, retuner, latency, counters\n"
    "  set-reference VALUE        the operator's reference r* (plant-output units; needs reference.source socket)\n"
    "  enable | disable           the operator's enable of the axis (disabled: the valve's safe command)\n"
    "  reset-faults               clear the latched faults whose cause is gone\n"
    "  reload                     re-read the config and apply what may change while running (as SIGHUP)\n"
    "  retuner freeze|thaw|analyze-now|status\n"
    "                             the online retuner (controller.tau_s: auto)\n"
    "  watch [--rate-hz N] [--window-s S]\n"
    "                             full-screen view: header and plots of r, y and u over the last S s\n"
    "                             (default 10 Hz, >= 5; 30 s); q or Ctrl-C quits. Needs a terminal; with\n"
    "                             --json it streams the records as JSON lines instead\n"
    "  record [DURATION] FILE [--rate-hz N] [--duration-s S]\n"
    "                             the cycle records as CSV with pdrd --trace's header and formats (pdr-report\n"
    "                             reads it), at N Hz (default: the loop's rate, one row per cycle, which\n"
    "                             pdr-report's integral metrics need), for DURATION (30, 30s, 2min, 1h) or S s of loop\n"
    "                             time, else until SIGINT/SIGTERM;\n"
    "                             FILE - is stdout; --json writes the record lines instead\n"
    "  metrics                    the status as Prometheus text (node_exporter's textfile collector)\n"
    "  identify step|relay KEY=VALUE... [--wait] [--yaml FILE]\n"
    "                             an identification experiment run by pdrd from the steady operating point\n"
    "                             (docs/commissioning.md). step: step_u=DU (controller units) [pulse_s=S];\n"
    "                             relay: d_high=DH d_low=DL hysteresis=E; both: max_excursion=Y (output\n"
    "                             units, required) [duration_s lead_s steady_window_s steady_band\n"
    "                             settle_timeout_s] [model=fopdt|ipdt]. --wait follows it with a progress bar\n"
    "                             and prints the model (Ctrl-C aborts the experiment); --yaml writes its model: block\n"
    "  identify result [--yaml FILE]\n"
    "                             the last experiment: the model with σ, the fit, the λ proposed, the files\n"
    "  abort                      end the running experiment (the safe command for a cycle, then the controller)\n"
    "\n"
    "options:\n"
    "  --socket PATH   pdrd's control socket (default: $PDR_SOCKET, else /run/pdr/pdrd.sock)\n"
    "  --json          print pdrd's reply (or the records) as JSON lines on stdout\n"
    "  --timeout-s S   how long to wait for a connection and each reply (default 5); record: for each record\n"
    "  --help          this text;  --version  pdrctl's version\n"
    "\n"
    "exit status: 0 ok; 1 pdrd refused the command (its error code and message on stderr); 2 usage error\n"
    "(or FILE cannot be written); 3 cannot connect (no socket, permission denied, nobody listening);\n"
    "4 protocol error or timeout (no reply within --timeout-s, a malformed reply, the connection lost)\n";

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Options {
  std::string socket;
  bool json = false;
  double timeout_s = 5.0;
  std::string command;
  std::vector<std::string> args;
  std::optional<double> rate_hz, window_s, duration_s;
  bool help = false, version = false;
  bool wait = false;      ///< identify: follow it to its end
  std::string yaml_file;  ///< identify: write the model: block here
};

/// A finite number, the whole text. nullopt otherwise.
std::optional<double> parse_number(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || !std::isfinite(v)) return std::nullopt;
  // strtod takes "0x1p3", "inf", leading blanks: only decimal numbers are meant
  if (s.find_first_of("xXpP \t\n") != std::string::npos) return std::nullopt;
  return v;
}

double positive(const std::string& option, const std::string& text, double max) {
  const auto v = parse_number(text);
  if (!v || !(*v > 0.0) || *v > max)
    throw UsageError(option + " " + text + ": expected a number in (0, " + format_number(max) + "]");
  return *v;
}

/// A time span: a number with an optional unit s, min (or m), h; seconds without one.
double duration_seconds(const std::string& what, const std::string& text) {
  static constexpr std::pair<const char*, double> kUnits[] = {{"min", 60.0}, {"s", 1.0}, {"m", 60.0}, {"h", 3600.0}};
  std::string number = text;
  double unit = 1.0;
  for (const auto& [suffix, seconds] : kUnits) {
    const std::string sfx = suffix;
    if (text.size() > sfx.size() && text.compare(text.size() - sfx.size(), sfx.size(), sfx) == 0) {
      number = text.substr(0, text.size() - sfx.size());
      unit = seconds;
      break;
    }
  }
  const auto v = parse_number(number);
  if (!v || !(*v > 0.0) || *v * unit > 1e9)
    throw UsageError(what + " " + text + ": DURATION must be a positive time span, e.g. 30, 30s, 2min, 1h");
  return *v * unit;
}

Options parse_cli(int argc, char** argv) {
  Options o;
  if (const char* env = std::getenv("PDR_SOCKET"); env != nullptr && *env != '\0') o.socket = env;
  else o.socket = kDefaultSocket;
  std::vector<std::string> positional;
  const std::vector<std::string> args(argv + 1, argv + argc);
  bool only_positional = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (only_positional || a == "-" || a.empty() || a[0] != '-' || (a.size() > 1 && a[1] != '-' && parse_number(a))) {
      positional.push_back(a);
      continue;
    }
    if (a == "--") {
      only_positional = true;
      continue;
    }
    if (a == "-h" || a == "--help") {
      o.help = true;
      continue;
    }
    std::string name = a, value;
    bool has_value = false;
    if (const auto eq = a.find('='); eq != std::string::npos && a.rfind("--", 0) == 0) {
      name = a.substr(0, eq);
      value = a.substr(eq + 1);
      has_value = true;
    }
    const auto take = [&]() -> std::string {
      if (has_value) return value;
      if (i + 1 >= args.size()) throw UsageError(name + " needs a value");
      return args[++i];
    };
    const auto flag = [&] {
      if (has_value) throw UsageError(name + " takes no value");
    };
    if (name == "--version") {
      flag();
      o.version = true;
    } else if (name == "--json") {
      flag();
      o.json = true;
    } else if (name == "--wait") {
      flag();
      o.wait = true;
    } else if (name == "--yaml") {
      o.yaml_file = take();
      if (o.yaml_file.empty()) throw UsageError("--yaml: the path is empty");
    } else if (name == "--socket") {
      o.socket = take();
      if (o.socket.empty()) throw UsageError("--socket: the path is empty");
    } else if (name == "--timeout-s") o.timeout_s = positive(name, take(), 86400.0);
    else if (name == "--rate-hz") o.rate_hz = positive(name, take(), 1e6);
    else if (name == "--window-s") o.window_s = positive(name, take(), 86400.0);
    else if (name == "--duration-s") o.duration_s = positive(name, take(), 1e9);
    else throw UsageError("unknown option " + name);
  }
  if (o.help || o.version) return o;
  if (positional.empty()) throw UsageError("no command");
  o.command = positional.front();
  o.args.assign(positional.begin() + 1, positional.end());

  const auto nargs = [&o](std::size_t n, const char* what) {
    if (o.args.size() != n) throw UsageError(o.command + ": " + what);
  };
  const std::string& c = o.command;
  if (c == "status" || c == "enable" || c == "disable" || c == "reset-faults" || c == "reload" || c == "metrics" ||
      c == "abort") {
    nargs(0, "takes no argument");
  } else if (c == "set-reference") {
    nargs(1, "needs one VALUE (a number)");
    if (!parse_number(o.args[0])) throw UsageError("set-reference " + o.args[0] + ": VALUE must be a finite number");
  } else if (c == "retuner") {
    nargs(1, "needs one of freeze, thaw, analyze-now, status");
    const std::string& a = o.args[0];
    if (a != "freeze" && a != "thaw" && a != "analyze-now" && a != "status")
      throw UsageError("retuner " + a + ": expected freeze, thaw, analyze-now or status");
  } else if (c == "identify") {
    if (o.args.empty()) throw UsageError("identify: needs step, relay or result");
    const std::string& k = o.args[0];
    if (k == "result") {
      nargs(1, "result takes no argument");
      if (o.wait) throw UsageError("identify result: --wait is for a new experiment");
    } else if (k == "step" || k == "relay") {
      for (std::size_t i = 1; i < o.args.size(); ++i) {
        const std::string& a = o.args[i];
        const auto eq = a.find('=');
        if (eq == std::string::npos || eq == 0) throw UsageError("identify " + k + ": '" + a + "' is not KEY=VALUE");
        const std::string key = a.substr(0, eq), value = a.substr(eq + 1);
        static const std::vector<std::string> kCommon = {"max_excursion", "duration_s", "lead_s", "steady_window_s",
                                                         "steady_band", "settle_timeout_s", "model"};
        static const std::vector<std::string> kStep = {"step_u", "pulse_s"};
        static const std::vector<std::string> kRelay = {"d_high", "d_low", "hysteresis"};
        const auto in = [&key](const std::vector<std::string>& v) { return std::find(v.begin(), v.end(), key) != v.end(); };
        if (!in(kCommon) && !in(k == "step" ? kStep : kRelay)) {
          std::string allowed;
          for (const auto* v : {&kCommon, k == "step" ? &kStep : &kRelay})
            for (const std::string& n : *v) allowed += (allowed.empty() ? "" : ", ") + n;
          throw UsageError("identify " + k + ": no KEY '" + key + "' (" + allowed + ")");
        }
        if (key == "model") {
          if (value != "fopdt" && value != "ipdt") throw UsageError("identify: model=" + value + ": fopdt or ipdt");
        } else if (!parse_number(value)) {
          throw UsageError("identify: " + a + ": VALUE must be a finite number");
        }
      }
      if (!o.yaml_file.empty() && !o.wait) throw UsageError("identify " + k + ": --yaml needs --wait (or use identify result --yaml)");
    } else {
      throw UsageError("identify " + k + ": expected step, relay or result");
    }
  } else if (c == "watch") {
    nargs(0, "takes no argument (options: --rate-hz N, --window-s S)");
    if (o.rate_hz && *o.rate_hz < 5.0)
      throw UsageError("watch --rate-hz " + format_number(*o.rate_hz) + ": at least 5 (the screen refreshes 5 times a second)");
  } else if (c == "record") {
    // record [DURATION] FILE: DURATION as in systemd's time spans (30, 30s, 2min, 1h; plain = s)
    if (o.args.size() == 2) {
      if (o.duration_s) throw UsageError("record: a DURATION and --duration-s; give one");
      o.duration_s = duration_seconds("record", o.args[0]);
      o.args.erase(o.args.begin());
    }
    nargs(1, "needs [DURATION] FILE (FILE - for stdout)");
  } else {
    throw UsageError("unknown command '" + c + "'");
  }
  if (o.rate_hz && c != "watch" && c != "record") throw UsageError(c + ": --rate-hz is for watch and record");
  if (o.window_s && c != "watch") throw UsageError(c + ": --window-s is for watch");
  if (o.duration_s && c != "record") throw UsageError(c + ": --duration-s is for record");
  if ((o.wait || !o.yaml_file.empty()) && c != "identify") throw UsageError(c + ": --wait and --yaml are for identify");
  return o;
}

// ---- signals: a self-pipe, so that poll() sees them -----------------------------------------------

int g_signal_pipe[2] = {-1, -1};

extern "C" void on_signal(int sig) {
  const int saved = errno;
  const auto b = static_cast<unsigned char>(sig);
  [[maybe_unused]] const ssize_t n = ::write(g_signal_pipe[1], &b, 1);
  errno = saved;
}

/// Catches `sigs` (no SA_RESTART) into the self-pipe; returns its read end.
int catch_signals(std::initializer_list<int> sigs) {
  if (g_signal_pipe[0] < 0 && ::pipe2(g_signal_pipe, O_CLOEXEC | O_NONBLOCK) != 0)
    throw std::runtime_error(std::string("pipe2: ") + std::strerror(errno));
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (const int s : sigs) ::sigaction(s, &sa, nullptr);
  return g_signal_pipe[0];
}

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

int refused(const std::string& what, const Reply& r) {
  std::cerr << "pdrctl: " << what << ": refused by pdrd: " << r.code << (r.message.empty() ? "" : ": ") << r.message
            << "\n";
  return kExitRefused;
}

// ---- the one-request commands -----------------------------------------------------------------------

int one_shot(const Options& o, const std::string& cmd, const json& args, const std::string& what,
             const std::function<void(const json&)>& print) {
  const auto deadline = Clock::now() + seconds(o.timeout_s);
  Connection c(o.socket, deadline);
  const Reply r = c.call(cmd, args, deadline);
  if (o.json) std::cout << r.line << "\n" << std::flush;
  if (!r.ok) return refused(what, r);
  if (!o.json) {
    print(r.body);
    std::cout << std::flush;
  }
  return kExitOk;
}

void print_queued(const std::string& what, const json& reply) {
  const auto serial = reply.find("serial");
  std::cout << what << ": queued";
  if (serial != reply.end() && serial->is_number()) std::cout << " as command #" << serial->dump();
  std::cout << "\n";
}

// ---- record (and watch --json): the subscription to a file --------------------------------------

/// Subscribes and writes each record (CSV rows, or the record lines as received with `raw_json`) to
/// `file` until `duration_s` of loop time, SIGINT or SIGTERM. `report`: print the rows written.
/// Without `requested_hz`, at the loop's rate (status's rate_hz): one row per cycle, which pdr-report's
/// integral metrics (sums times Ts) need.
int stream(const Options& o, const std::string& file, std::optional<double> requested_hz,
           std::optional<double> duration_s, bool raw_json, bool report) {
  ::signal(SIGPIPE, SIG_IGN);
  const auto timeout = seconds(o.timeout_s);
  auto deadline = Clock::now() + timeout;
  Connection c(o.socket, deadline);
  double rate_hz = requested_hz.value_or(0.0);
  if (!requested_hz) {
    const Reply st = c.call("status", json::object(), deadline);
    if (!st.ok) return refused(o.command + " (status, for the loop's rate)", st);
    const auto r = st.body.find("rate_hz");
    if (r == st.body.end() || !r->is_number() || !(r->get<double>() > 0.0))
      throw ProtocolError("status reply without a positive rate_hz: " + st.line);
    rate_hz = r->get<double>();
  }
  const Reply sub = c.call("subscribe", json{{"rate_hz", rate_hz}}, deadline);
  if (!sub.ok) return refused(o.command, sub);
  // From here SIGINT and SIGTERM end the recording (flushed); before, they end pdrctl at once.
  const int sig_fd = catch_signals({SIGINT, SIGTERM});

  const bool to_stdout = file == "-";
  std::FILE* out = to_stdout ? stdout : std::fopen(file.c_str(), "w");
  if (out == nullptr) {
    std::cerr << "pdrctl: " << o.command << ": cannot open " << file << " for writing: " << std::strerror(errno) << "\n";
    return kExitUsage;
  }
  const std::string shown = to_stdout ? std::string("stdout") : file;
  std::uint64_t rows = 0;
  double t_first = NAN, t_last = NAN;
  std::optional<std::string> write_error;
  bool reader_gone = false;  // stdout's reader went away (EPIPE): a normal end
  const auto put = [&](const std::string& s) {
    if (write_error || reader_gone) return;
    if (std::fwrite(s.data(), 1, s.size(), out) != s.size()) {
      if (errno == EPIPE) reader_gone = true;
      else write_error = std::strerror(errno);
    }
  };
  const auto finish = [&]() -> int {
    if (std::fflush(out) != 0 && !reader_gone && !write_error) {
      if (errno == EPIPE) reader_gone = true;
      else write_error = std::strerror(errno);
    }
    if (!to_stdout && std::fclose(out) != 0 && !write_error) write_error = std::strerror(errno);
    out = nullptr;
    if (report) {
      std::ostream& os = to_stdout ? std::cerr : std::cout;
      os << "pdrctl: " << rows << (raw_json ? " records" : " rows") << " written to " << shown;
      if (rows > 0) {
        char span[96];
        std::snprintf(span, sizeof span, " (t_s %.3f to %.3f)", t_first, t_last);
        os << span;
      }
      os << "\n" << std::flush;
    }
    if (write_error) {
      std::cerr << "pdrctl: " << o.command << ": writing " << shown << ": " << *write_error << "\n";
      return kExitUsage;
    }
    return kExitOk;
  };
  if (!raw_json) put(std::string(kCsvHeader));

  const auto record_gap = timeout + seconds(1.0 / rate_hz);
  auto last_record = Clock::now();
  auto last_flush = Clock::now();
  try {
    for (;;) {
      bool done = false;
      // What is readable now, at most 4096 lines, so that a signal is seen between batches.
      bool more = true;  // the batch ended at its bound: lines may be buffered, do not wait
      for (int taken = 0; taken < 4096; ++taken) {
        const std::optional<Message> m = c.next(Clock::time_point{});
        if (!m) {
          more = false;
          break;
        }
        if (!m->is_record()) {
          if (const auto err = error_of(*m)) throw ProtocolError("pdrd ended the subscription: " + *err);
          continue;
        }
        Record rec;
        try {
          rec = parse_record(m->json["record"]);
        } catch (const std::invalid_argument& e) {
          throw ProtocolError(std::string("malformed record from pdrd: ") + e.what() + ": " + m->line);
        }
        last_record = Clock::now();
        if (rows == 0) t_first = rec.t_s;
        // Judged in periods of the subscription with the server's grid tolerance (1e-6 periods), so that
        // S s at N Hz are S·N rows although t_s is cycle · period in floating point.
        if (duration_s && (rec.t_s - t_first) * rate_hz + 1e-6 >= *duration_s * rate_hz) {
          done = true;
          break;
        }
        put(raw_json ? m->line + "\n" : csv_row(rec));
        ++rows;
        t_last = rec.t_s;
      }
      if (done || write_error || reader_gone) break;
      const auto now = Clock::now();
      if (to_stdout || now - last_flush >= std::chrono::seconds(1)) {
        if (std::fflush(out) != 0) {
          if (errno == EPIPE) reader_gone = true;
          else write_error = std::strerror(errno);
          break;
        }
        last_flush = now;
      }
      pollfd fds[2] = {{c.fd(), POLLIN, 0}, {sig_fd, POLLIN, 0}};
      // pdrd publishes every cycle it runs: a gap of more than a subscription period and the
      // timeout means its loop (or its supervisor) has stopped.
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(last_record + record_gap - now).count();
      if (left <= 0) {
        throw ProtocolError("no record from pdrd within " + format_number(o.timeout_s + 1.0 / rate_hz) +
                            " s (--timeout-s and one period of --rate-hz): is its loop stalled?");
      }
      const int rc = ::poll(fds, 2, more ? 0 : static_cast<int>(std::min<long long>(left, 1000)));
      if (rc < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
      if (rc > 0 && (fds[1].revents & POLLIN) != 0) break;  // SIGINT or SIGTERM: a normal end
    }
  } catch (const ProtocolError&) {
    finish();
    throw;
  }
  return finish();
}

/// Writes the reply's model: block to o.yaml_file. Exit status: 0, or kExitUsage when it cannot.
int write_yaml(const Options& o, const json& reply) {
  const auto y = reply.find("yaml");
  if (y == reply.end() || !y->is_string()) {
    std::cerr << "pdrctl: identify: no model to write to " << o.yaml_file << "\n";
    return kExitRefused;
  }
  std::FILE* f = std::fopen(o.yaml_file.c_str(), "w");
  const std::string text = y->get<std::string>() + "\n";
  if (f == nullptr || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fclose(f) != 0) {
    std::cerr << "pdrctl: identify: cannot write " << o.yaml_file << ": " << std::strerror(errno) << "\n";
    return kExitUsage;
  }
  std::cout << "model: written to " << o.yaml_file << "\n";
  return kExitOk;
}

/// identify step|relay: the request; with --wait, the experiment followed to its end (a progress
/// line, rewritten in place on a terminal), its result printed; Ctrl-C sends abort.
int identify(const Options& o) {
  json args{{"kind", o.args[0]}};
  for (std::size_t i = 1; i < o.args.size(); ++i) {
    const auto eq = o.args[i].find('=');
    const std::string key = o.args[i].substr(0, eq), value = o.args[i].substr(eq + 1);
    if (key == "model") args[key] = value;
    else args[key] = *parse_number(value);
  }
  auto deadline = Clock::now() + seconds(o.timeout_s);
  Connection c(o.socket, deadline);
  const Reply q = c.call("identify", args, deadline);
  if (o.json && !o.wait) std::cout << q.line << "\n" << std::flush;
  if (!q.ok) return refused("identify " + o.args[0], q);
  if (!o.json) print_queued("identify " + o.args[0], q.body);
  if (!o.wait) return kExitOk;
  const std::uint64_t serial = q.body.value("serial", std::uint64_t{0});
  const int sig_fd = catch_signals({SIGINT, SIGTERM});
  const bool tty = ::isatty(STDOUT_FILENO) == 1 && !o.json;
  std::string last_line;
  for (;;) {
    deadline = Clock::now() + seconds(o.timeout_s);
    const Reply r = c.call("identification", json::object(), deadline);
    if (!r.ok) return refused("identification", r);
    const std::string state = r.body.value("state", std::string());
    if (r.body.value("serial", std::uint64_t{0}) != serial && state != "idle") {
      if (tty && !last_line.empty()) std::cout << "\n";
      std::cerr << "pdrctl: identify: another identification (#" << r.body.value("serial", std::uint64_t{0})
                << ") replaced #" << serial << "; `pdrctl identify result` shows it\n";
      return kExitRefused;
    }
    if (state == "done" || state == "failed") {
      if (tty && !last_line.empty()) std::cout << "\n";
      if (o.json) std::cout << r.line << "\n";
      else std::cout << identification_text(r.body);
      std::cout << std::flush;
      if (state == "failed") {
        std::cerr << "pdrctl: identify: no model: " << r.body.value("reason", std::string("-")) << "\n";
        return kExitRefused;
      }
      return o.yaml_file.empty() ? kExitOk : write_yaml(o, r.body);
    }
    std::string line = identification_line(r.body);
    if (!line.empty() && line.back() == '\n') line.pop_back();
    if (!o.json && line != last_line) {
      if (tty) std::cout << "\r\033[K" << line << std::flush;
      else if (line.substr(0, 40) != last_line.substr(0, 40) || last_line.empty()) std::cout << line << "\n" << std::flush;
      last_line = line;
    }
    pollfd fd{sig_fd, POLLIN, 0};
    if (::poll(&fd, 1, 500) > 0 && (fd.revents & POLLIN) != 0) {
      if (tty) std::cout << "\n";
      std::cerr << "pdrctl: interrupted: aborting the experiment\n";
      deadline = Clock::now() + seconds(o.timeout_s);
      const Reply a = c.call("abort", json::object(), deadline);
      if (!a.ok) return refused("abort", a);
      return kExitRefused;
    }
  }
}

int run(const Options& o) {
  const std::string& c = o.command;
  if (c == "identify" && o.args[0] == "result") {
    const auto deadline = Clock::now() + seconds(o.timeout_s);
    Connection conn(o.socket, deadline);
    const Reply r = conn.call("identification", json::object(), deadline);
    if (o.json) std::cout << r.line << "\n" << std::flush;
    if (!r.ok) return refused("identify result", r);
    if (!o.json) std::cout << identification_text(r.body) << std::flush;
    return o.yaml_file.empty() ? kExitOk : write_yaml(o, r.body);
  }
  if (c == "identify") return identify(o);
  if (c == "abort") return one_shot(o, c, json::object(), c, [&c](const json& r) { print_queued(c, r); });
  if (c == "status" || c == "metrics")
    return one_shot(o, "status", json::object(), c, [&c](const json& r) {
      std::cout << (c == "status" ? status_text(r) : metrics_text(r));
    });
  if (c == "set-reference") {
    const double v = *parse_number(o.args[0]);
    const std::string what = "set-reference " + o.args[0];
    return one_shot(o, c, json{{"value", v}}, what, [&what](const json& r) { print_queued(what, r); });
  }
  if (c == "enable" || c == "disable" || c == "reset-faults")
    return one_shot(o, c, json::object(), c, [&c](const json& r) { print_queued(c, r); });
  if (c == "reload")
    return one_shot(o, c, json::object(), c, [](const json& r) {
      const auto m = r.find("message");
      std::cout << "reload: " << (m != r.end() && m->is_string() ? m->get<std::string>() : std::string("done")) << "\n";
    });
  if (c == "retuner")
    return one_shot(o, c, json{{"action", o.args[0]}}, "retuner " + o.args[0], [](const json& r) {
      const auto rt = r.find("retuner");
      std::cout << retuner_text(rt != r.end() ? *rt : json());
    });
  if (c == "record") return stream(o, o.args[0], o.rate_hz, o.duration_s, o.json, true);
  if (c == "watch") {
    const double rate = o.rate_hz.value_or(10.0);
    if (o.json) return stream(o, "-", rate, std::nullopt, true, false);
    if (::isatty(STDOUT_FILENO) != 1)
      throw UsageError(
          "watch: stdout is not a terminal; for a file or a pipe use `pdrctl record FILE` (CSV) or `pdrctl watch "
          "--json` (JSON lines)");
    WatchOptions w;
    w.socket = o.socket;
    w.rate_hz = rate;
    w.window_s = o.window_s.value_or(30.0);
    w.timeout_s = o.timeout_s;
    w.catch_signals = [] { return catch_signals({SIGINT, SIGTERM, SIGWINCH, SIGTSTP}); };
    ::signal(SIGPIPE, SIG_IGN);
    return run_watch(w);
  }
  throw UsageError("unknown command '" + c + "'");
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    o = parse_cli(argc, argv);
    if (o.help) {
      std::cout << kUsage;
      return kExitOk;
    }
    if (o.version) {
      std::cout << "pdrctl " << PDRCTL_VERSION << "\n";
      return kExitOk;
    }
    return run(o);
  } catch (const UsageError& e) {
    std::cerr << "pdrctl: " << e.what() << "\n(pdrctl --help lists the commands and options)\n";
    return kExitUsage;
  } catch (const ConnectError& e) {
    std::cerr << "pdrctl: " << e.what() << "\n";
    return kExitConnect;
  } catch (const TimeoutError& e) {
    std::cerr << "pdrctl: " << (o.command.empty() ? "" : o.command + ": ") << e.what() << " within "
              << format_number(o.timeout_s) << " s (--timeout-s)\n";
    return kExitProtocol;
  } catch (const ProtocolError& e) {
    std::cerr << "pdrctl: " << (o.command.empty() ? "" : o.command + ": ") << e.what() << "\n";
    return kExitProtocol;
  } catch (const std::exception& e) {
    std::cerr << "pdrctl: " << (o.command.empty() ? "" : o.command + ": ") << e.what() << "\n";
    return kExitProtocol;
  } catch (...) {
    std::cerr << "pdrctl: unknown error\n";
    return kExitProtocol;
  }
}
