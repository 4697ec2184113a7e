#pragma once
/// @file
/// `pdrctl watch`: the full-screen terminal view of a running pdrd. A subscription (one connection)
/// feeds the plots and the fast part of the header; a status request on a second connection, once
/// a second, the slow part (state, retuner, latency, counters). ANSI only: the alternate screen, the
/// cursor hidden, stdin without echo and line buffering (so that `q` quits), all restored on every
/// way out that is not SIGKILL (q, SIGINT, SIGTERM, an error; SIGTSTP restores and stops, SIGCONT
/// resumes). SIGWINCH re-reads the size (TIOCGWINSZ; 80x24 when the terminal says nothing).

#include <deque>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pdrctl/format.hpp"

namespace pdr::ctl {

struct WatchOptions {
  std::string socket;
  double rate_hz = 10.0;    ///< the subscription's rate (≥ 5: the screen refreshes at least 5 times a second)
  double window_s = 30.0;   ///< the plots' span of loop time
  double timeout_s = 5.0;   ///< for the subscription's reply and each status request
  /// Catches SIGINT, SIGTERM, SIGWINCH and SIGTSTP into a self-pipe and returns its read end (the
  /// handlers write the signal number); called once the subscription is accepted, so that until
  /// then Ctrl-C ends pdrctl at once.
  std::function<int()> catch_signals;
};

/// Runs the view until q, SIGINT or SIGTERM (exit status 0). @throws ConnectError, ProtocolError
/// (the subscription lost), the terminal restored first. Returns kExitRefused when pdrd refuses the
/// subscription (the message printed).
int run_watch(const WatchOptions& opt);

/// What one frame shows.
struct WatchView {
  const std::deque<Record>* records = nullptr;  ///< the newest last; at least the last window_s of t_s
  nlohmann::json status;                        ///< the newest status reply (null: none yet)
  std::string status_error;                     ///< why the status is missing or old ("" when fresh)
  double since_record_s = 0.0;                  ///< wall seconds since the newest record arrived
  double window_s = 30.0;
  double rate_hz = 10.0;
  std::string socket;
};

/// The frame: `rows` lines of at most `cols` characters (ASCII only, so characters are columns):
/// three header lines, then the r/y panel (r '.', y 'o') and the u panel ('+'), each under a title
/// line, two thirds and one third of the rows left; only the first panel when fewer than 8 rows
/// are left, none below 4.
std::vector<std::string> render_watch(const WatchView& view, int cols, int rows);

}  // namespace pdr::ctl
