#include "pdrctl/watch.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "common/format.hpp"
#include "pdrctl/client.hpp"

namespace pdr::ctl {

namespace {

using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kFramePeriod = 100ms;   // 10 frames a second (at least 5 is the promise)
constexpr auto kStatusPeriod = 1s;
constexpr int kMaxLinesPerPass = 4096;

std::string fit(std::string s, int cols) {
  if (cols <= 0) return "";
  if (s.size() > static_cast<std::size_t>(cols)) s.resize(static_cast<std::size_t>(cols));
  return s;
}

std::string g(double v) { return std::isfinite(v) ? format_number(v) : "-"; }

const json* member(const json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

/// A number member as %.6g (decimals < 0) or %.<decimals>f; "-" when absent or null.
std::string num(const json& j, const char* key, int decimals = -1) {
  const json* m = member(j, key);
  if (m == nullptr || !m->is_number()) return "-";
  if (decimals < 0) return format_number(m->get<double>());
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, m->get<double>());
  return buf;
}

std::string str(const json& j, const char* key, const char* fallback = "-") {
  const json* m = member(j, key);
  return m != nullptr && m->is_string() ? m->get<std::string>() : fallback;
}

std::string flag_names(std::uint32_t flags) {
  std::string out;
  for (std::size_t i = 0; i < kFlagNames.size(); ++i) {
    if ((flags & (1U << i)) == 0 || kFlagNames[i] == "controlled" || kFlagNames[i] == "fresh") continue;
    if (!out.empty()) out += ',';
    out += kFlagNames[i];
  }
  return out;
}

// ---- the terminal --------------------------------------------------------------------------------

void write_all(const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::write(STDOUT_FILENO, s.data() + off, s.size() - off);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      return;  // the terminal is gone: nothing to show anything on
    }
  }
}

/// The alternate screen, the cursor hidden and stdin without echo and line buffering, restored by
/// the destructor (and by suspend()).
class Terminal {
 public:
  Terminal() {
    have_tty_in_ = ::isatty(STDIN_FILENO) == 1 && ::tcgetattr(STDIN_FILENO, &saved_) == 0;
    enter();
  }
  ~Terminal() { leave(); }
  Terminal(const Terminal&) = delete;
  Terminal& operator=(const Terminal&) = delete;
  bool reads_keys() const noexcept { return have_tty_in_; }
  void suspend() { leave(); }
  void resume() { enter(); }

 private:
  void enter() {
    if (active_) return;
    if (have_tty_in_) {
      termios raw = saved_;
      raw.c_lflag &= ~static_cast<tcflag_t>(ICANON | ECHO);  // ISIG stays: Ctrl-C is SIGINT
      raw.c_cc[VMIN] = 0;
      raw.c_cc[VTIME] = 0;
      ::tcsetattr(STDIN_FILENO, TCSANOW, &raw);
    }
    write_all("\x1b[?1049h\x1b[?25l\x1b[H\x1b[2J");
    active_ = true;
  }
  void leave() {
    if (!active_) return;
    write_all("\x1b[?25h\x1b[?1049l");
    if (have_tty_in_) ::tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
    active_ = false;
  }
  termios saved_{};
  bool have_tty_in_ = false;
  bool active_ = false;
};

void terminal_size(int& cols, int& rows) {
  winsize ws{};
  if (::ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 && ws.ws_row > 0) {
    cols = ws.ws_col;
    rows = ws.ws_row;
  } else {
    cols = 80;
    rows = 24;
  }
}

}  // namespace

std::vector<std::string> render_watch(const WatchView& v, int cols, int rows) {
  std::vector<std::string> out;
  if (rows <= 0 || cols <= 0) return out;
  const Record* last = v.records != nullptr && !v.records->empty() ? &v.records->back() : nullptr;
  const json& st = v.status;

  // Header: what and where (status, once a second; faults from the newest record).
  std::string h0 = "pdrd " + str(st, "state", "?") + "  faults: " + (last ? fault_names(last->faults) : "-") + "  " +
                   str(st, "controller", "") + " " + num(st, "rate_hz") + " Hz  up " +
                   format_duration(member(st, "uptime_s") && (*member(st, "uptime_s")).is_number()
                                       ? (*member(st, "uptime_s")).get<double>()
                                       : -1.0);
  if (const json* stalled = member(st, "heartbeat_stalled"); stalled && stalled->is_boolean() && stalled->get<bool>())
    h0 += "  HEARTBEAT STALLED";
  h0 += "   (q quits)";
  // The signals, from the newest record.
  std::string h1;
  if (last != nullptr) {
    char spool[32];
    std::snprintf(spool, sizeof spool, "%.1f", last->spool_percent);
    h1 = "r " + g(last->r) + "  y " + g(last->y) + "  e " + g(last->e) + "  u " + g(last->u) + " (" + spool +
         " %)  u_2 " + g(last->u_2) + "  tau " + (last->tau_s > 0.0 ? g(last->tau_s) + " s" : std::string("off")) +
         "  t " + g(last->t_s) + " s";
    const std::string flags = flag_names(last->flags);
    if (!flags.empty()) h1 += "  [" + flags + "]";
  } else {
    h1 = "no record yet";
  }
  if (v.since_record_s > 1.0) h1 += "  NO RECORD FOR " + format_duration(v.since_record_s);
  // The slow part: retuner, latency, overruns.
  std::string h2;
  const json* rt = member(st, "retuner");
  if (rt != nullptr && rt->is_object()) {
    h2 = "retuner " + str(*rt, "state") + " f0 " + num(*rt, "f0_hz") + " Hz";
    if (const json* d = member(*rt, "last_decision"); d != nullptr && d->is_object())
      h2 += " (last: " + str(*d, "action") + " at t " + num(*d, "t_s", 1) + ")";
    h2 += "  ";
  } else if (st.is_object()) {
    h2 = "no retuner  ";
  }
  if (const json* lat = member(st, "latency"); lat != nullptr && lat->is_object()) {
    const json* w = member(*lat, "wake_last_window");
    const json* e = member(*lat, "exec_last_window");
    if (w != nullptr && e != nullptr)
      h2 += "wake p99 " + num(*w, "p99_us", 1) + " max " + num(*w, "max_us", 1) + " us, exec p99 " +
            num(*e, "p99_us", 1) + " us (last " + num(*lat, "window_s") + " s)  ";
  }
  if (const json* c = member(st, "counters"); c != nullptr && c->is_object())
    h2 += "overruns " + num(*c, "overruns", 0);
  if (!v.status_error.empty()) h2 = "status: " + v.status_error + "  " + h2;
  const json* ident = member(st, "identification");
  std::string h3 = ident != nullptr ? identification_line(*ident) : std::string();
  if (!h3.empty() && h3.back() == '\n') h3.pop_back();
  for (const std::string& line : {h0, h1, h2, h3})
    if (static_cast<int>(out.size()) < rows && !line.empty()) out.push_back(fit(line, cols));

  // The panels.
  const std::size_t header_lines = out.size();
  const int left = rows - static_cast<int>(out.size());
  int top = 0, bottom = 0;  // panel heights, their title lines not counted
  if (left - 2 >= 8) {
    top = (left - 2) * 2 / 3;
    bottom = left - 2 - top;
  } else if (left - 1 >= 4) {
    top = left - 1;
  }
  if (top == 0) {
    while (static_cast<int>(out.size()) < rows) out.push_back(out.size() == header_lines ? fit("(terminal too small for the plots)", cols) : "");
    return out;
  }
  const double t1 = last != nullptr ? last->t_s : 0.0;
  const double t0 = t1 - v.window_s;
  PlotSeries r{'.', {}}, y{'o', {}}, u{'+', {}};
  if (v.records != nullptr) {
    for (const Record& rec : *v.records) {
      r.points.emplace_back(rec.t_s, rec.r);
      y.points.emplace_back(rec.t_s, rec.y);
      u.points.emplace_back(rec.t_s, rec.u);
    }
  }
  PlotOptions po;
  po.t0 = t0;
  po.t1 = t1;
  po.width = cols;
  po.t0_label = "-" + g(v.window_s) + " s";
  po.t1_label = last != nullptr ? "now (t = " + g(t1) + " s)" : "now";
  out.push_back(fit("-- r (.) and y (o), last " + g(v.window_s) + " s at " + g(v.rate_hz) + " Hz, " + v.socket, cols));
  po.height = top;
  for (std::string& line : plot({r, y}, po)) out.push_back(fit(std::move(line), cols));
  if (bottom > 0) {
    out.push_back(fit("-- u (+)", cols));
    po.height = bottom;
    for (std::string& line : plot({u}, po)) out.push_back(fit(std::move(line), cols));
  }
  while (static_cast<int>(out.size()) < rows) out.emplace_back();
  out.resize(static_cast<std::size_t>(rows));
  return out;
}

int run_watch(const WatchOptions& opt) {
  const auto timeout = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(opt.timeout_s));
  auto deadline = Clock::now() + timeout;
  Connection sub(opt.socket, deadline);
  const Reply subscribed = sub.call("subscribe", json{{"rate_hz", opt.rate_hz}}, deadline);
  if (!subscribed.ok) {
    std::cerr << "pdrctl: watch: pdrd refused the subscription: " << subscribed.code << ": " << subscribed.message << "\n";
    return kExitRefused;
  }
  const int signal_fd = opt.catch_signals();
  // The status connection: a second client; its failures are shown, never fatal.
  std::unique_ptr<Connection> stat;
  json status;
  std::string status_error;
  std::uint64_t pending = 0;  // the id of the status request in flight (0: none)
  Clock::time_point pending_since{}, next_status = Clock::now();

  std::deque<Record> records;
  Clock::time_point last_record = Clock::now();
  // Records kept: the window and a little more (the oldest are dropped by t_s anyway).
  const auto max_records = static_cast<std::size_t>(std::ceil(opt.window_s * opt.rate_hz * 1.5)) + 16;

  Terminal term;
  int cols = 80, rows = 24;
  terminal_size(cols, rows);
  Clock::time_point next_frame = Clock::now();
  std::string prev_frame;

  for (;;) {
    const auto now = Clock::now();
    // The subscription: what is readable now, bounded so that a fast stream cannot starve the
    // frames and the keys.
    for (int taken = 0; taken < kMaxLinesPerPass; ++taken) {
      const std::optional<Message> m = sub.next(Clock::time_point{});
      if (!m) break;
      if (!m->is_record()) {
        if (const auto err = error_of(*m)) throw ProtocolError("pdrd ended the subscription: " + *err);
        continue;  // another reply: nothing was asked on this connection but subscribe
      }
      Record rec;
      try {
        rec = parse_record(m->json["record"]);
      } catch (const std::invalid_argument& e) {
        throw ProtocolError(std::string("malformed record from pdrd: ") + e.what() + ": " + m->line);
      }
      if (!records.empty() && rec.t_s < records.back().t_s) records.clear();  // the loop's time went back
      records.push_back(rec);
      last_record = now;
      while (!records.empty() && (records.front().t_s < rec.t_s - opt.window_s || records.size() > max_records))
        records.pop_front();
    }
    // The status: a reply to the pending request, a new request once a second.
    try {
      if (!stat && now >= next_status) {
        stat = std::make_unique<Connection>(opt.socket, now + timeout);
      }
      if (stat && pending != 0) {
        while (pending != 0) {
          const std::optional<Message> m = stat->next(Clock::time_point{});
          if (!m) break;
          const Reply r = to_reply(*m, pending);
          if (r.ok) {
            status = r.body;
            status_error.clear();
          } else {
            status_error = "refused: " + r.code + ": " + r.message;
          }
          pending = 0;
        }
        if (pending != 0 && now - pending_since > timeout) {
          throw TimeoutError("no status reply within " + format_number(opt.timeout_s) + " s");
        }
      }
      if (stat && pending == 0 && now >= next_status) {
        pending = stat->send("status", json::object(), now + timeout);
        pending_since = now;
        next_status = now + kStatusPeriod;
      }
    } catch (const std::exception& e) {  // shown; a new connection next second
      status_error = e.what();
      stat.reset();
      pending = 0;
      next_status = now + kStatusPeriod;
    }
    // A frame.
    if (now >= next_frame) {
      WatchView view;
      view.records = &records;
      view.status = status;
      view.status_error = status_error;
      view.since_record_s = std::chrono::duration<double>(now - last_record).count();
      view.window_s = opt.window_s;
      view.rate_hz = opt.rate_hz;
      view.socket = opt.socket;
      std::string frame = "\x1b[H";
      const std::vector<std::string> lines = render_watch(view, cols, rows);
      for (std::size_t i = 0; i < lines.size(); ++i) {
        frame += lines[i];
        frame += "\x1b[K";
        if (i + 1 < lines.size()) frame += "\r\n";
      }
      frame += "\x1b[J";
      if (frame != prev_frame) write_all(frame);
      prev_frame = std::move(frame);
      next_frame = now + kFramePeriod;
    }
    // Wait: the subscription, the status reply, a key, a signal, or the next frame.
    std::vector<pollfd> fds;
    fds.push_back(pollfd{sub.fd(), POLLIN, 0});
    fds.push_back(pollfd{signal_fd, POLLIN, 0});
    if (term.reads_keys()) fds.push_back(pollfd{STDIN_FILENO, POLLIN, 0});
    if (stat && pending != 0) fds.push_back(pollfd{stat->fd(), POLLIN, 0});
    auto wake = next_frame;
    if (pending == 0) wake = std::min(wake, next_status);
    const auto wait = std::chrono::ceil<std::chrono::milliseconds>(wake - Clock::now()).count();
    const int rc = ::poll(fds.data(), fds.size(), static_cast<int>(std::clamp<long long>(wait, 0, 1000)));
    if (rc < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
    if (rc <= 0) continue;
    if ((fds[1].revents & POLLIN) != 0) {
      unsigned char sigs[64];
      const ssize_t n = ::read(signal_fd, sigs, sizeof sigs);
      for (ssize_t i = 0; i < n; ++i) {
        if (sigs[i] == SIGINT || sigs[i] == SIGTERM) return kExitOk;
        if (sigs[i] == SIGWINCH) {
          terminal_size(cols, rows);
          prev_frame.clear();
          write_all("\x1b[2J");
          next_frame = Clock::now();
        }
        if (sigs[i] == SIGTSTP) {
          term.suspend();
          ::kill(::getpid(), SIGSTOP);  // until SIGCONT
          term.resume();
          terminal_size(cols, rows);
          prev_frame.clear();
          next_frame = Clock::now();
        }
      }
    }
    if (term.reads_keys() && (fds[2].revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) return kExitOk;  // no terminal
    if (term.reads_keys() && (fds[2].revents & POLLIN) != 0) {
      char keys[64];
      const ssize_t n = ::read(STDIN_FILENO, keys, sizeof keys);
      for (ssize_t i = 0; i < n; ++i)
        if (keys[i] == 'q' || keys[i] == 'Q') return kExitOk;
    }
  }
}

}  // namespace pdr::ctl
