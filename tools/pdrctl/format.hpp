#pragma once
/// @file
/// pdrctl's output, as pure functions of what pdrd sent: the status summary, the Prometheus text
/// exposition of a status, the CSV rows of `record` (pdrd --trace's columns and number formats), and
/// the ASCII plot of `watch`. Nothing here does I/O, and nothing throws for content a daemon sends
/// (a member missing, null or of another type is shown as "-" or NaN), except parse_record(), which
/// refuses a record it cannot write faithfully.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace pdr::ctl {

/// The faults in bit order: bit i of a record's "faults" is kFaultNames[i]. A copy of the order of
/// runtime::Fault (src/runtime/fault_latch.hpp), which pdrctl may not include; the protocol does not
/// send the names with the bits.
inline constexpr std::array<std::string_view, 15> kFaultNames = {
    "EncoderStale",     "EncoderRejected", "TxOverflow", "LinkDown",   "BusOff",
    "RxOverflow",       "Overrun",         "ParamRejected", "InternalError", "SetpointStale",
    "SetpointRejected", "NodeLost",        "NodeReset",  "ValveFault", "NodeEmergency"};
/// The record flag bits in bit order (runtime::kCycleFresh … kCycleExperiment, src/runtime/telemetry.hpp).
inline constexpr std::array<std::string_view, 7> kFlagNames = {"fresh",      "safe",     "saturated", "switching",
                                                               "controlled", "disabled", "experiment"};
/// The axis states pdrd reports (app::AxisState, src/app/live_stats.cpp).
inline constexpr std::array<std::string_view, 5> kStateNames = {"starting", "waiting", "safe", "disabled",
                                                                "controlling"};

/// "EncoderStale,Overrun" for the set bits (an unknown bit as "bit13"); "none" for 0.
std::string fault_names(std::uint32_t bits);

/// One record of a subscription ({"record":{…}}'s object), as pdrd --trace writes a cycle.
struct Record {
  double t_s = 0.0, r = 0.0, y = 0.0, u = 0.0, spool_percent = 0.0, e = 0.0, y_3 = 0.0, u_2 = 0.0, tau_s = 0.0;
  std::uint32_t faults = 0, flags = 0;
  double wake_latency_us = 0.0, exec_us = 0.0;
};
/// The record object of a record line. null (pdrd's NaN or ±inf) reads as NaN.
/// @throws std::invalid_argument naming the first member that is missing or not a number (faults
/// and flags: not an unsigned 32-bit integer).
Record parse_record(const nlohmann::json& record);

/// The header of pdrd --trace (src/app/trace_writer.cpp), with its '\n'.
inline constexpr std::string_view kCsvHeader =
    "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n";
/// One CSV row, with its '\n', in pdrd --trace's formats:
/// %.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f.
std::string csv_row(const Record& r);

/// The readable summary of a status reply (`pdrctl status`), several lines, each ending in '\n'.
std::string status_text(const nlohmann::json& status);
/// The retuner part of a status (or of a `retuner` reply's "retuner" member): one or two lines.
std::string retuner_text(const nlohmann::json& retuner);

/// "[#######-----------]": `fraction` (clamped to [0, 1]) of `width` cells filled.
std::string progress_bar(double fraction, int width);
/// The identification part of a status (its "identification" member), one line: kind, state,
/// phase, elapsed, remaining, a progress bar, the reason of a failure; "" when idle.
std::string identification_line(const nlohmann::json& identification);
/// An `identification` reply for people: the line above, then (done) the model with its σ, the
/// fit's quality, the λ proposed with its certificate, the files, the offline command, the YAML.
std::string identification_text(const nlohmann::json& identification);

/// A status reply as Prometheus text exposition (format 0.0.4: `# HELP`, `# TYPE`, then the
/// family's samples), for node_exporter's textfile collector. Unknown values are NaN.
std::string metrics_text(const nlohmann::json& status);

/// Seconds as "1d 02h 03m 04s" / "2h 03m 04s" / "3m 04s" / "4.2s"; "-" when not finite or negative.
std::string format_duration(double s);

// ---- the ASCII plot of `watch` ------------------------------------------------------------------

/// One series of a panel: its points (t, value) and the character that marks them.
struct PlotSeries {
  char mark = '*';
  std::vector<std::pair<double, double>> points;
};

struct PlotOptions {
  double t0 = 0.0, t1 = 1.0;        ///< the time axis, left to right (t1 > t0)
  int width = 80, height = 12;      ///< the panel's size in characters, labels included
  std::optional<double> y_min, y_max;  ///< the value axis; by default the series' range in [t0, t1]
  std::string t0_label, t1_label;   ///< under the axis at its ends (default: t0, t1 as %.4g)
};

/// Width of the value labels at the left of each row; the row's '|' follows them.
inline constexpr int kPlotLabelWidth = 9;

/// A panel of `height` lines of exactly `width` characters each:
///   rows 0 … h-1 (h = height - 2): kPlotLabelWidth characters of value label (the top row shows the
///     axis maximum, the bottom row its minimum, row (h-1)/2 the value there, each as %.4g, right
///     aligned), '|', then w = width - kPlotLabelWidth - 1 plot columns;
///   row h: the axis, kPlotLabelWidth spaces, '+', w '-';
///   row h+1: t0_label under the first plot column, t1_label ending at the last.
/// A point (t, v) with t in [t0, t1] and v finite is drawn at plot column
/// round((t - t0) / (t1 - t0) · (w - 1)) and row round((y_max - v) / (y_max - y_min) · (h - 1)),
/// i.e. line row, character kPlotLabelWidth + 1 + column; values outside [y_min, y_max] are clamped
/// to the edge rows. Series are drawn in order: a later series' mark replaces an earlier one's in the
/// same cell. The default range is the minimum and maximum of the drawn values; a range of zero
/// width is widened to v ± max(|v|·1e-3, 1e-9) (a flat line in the middle row). With width <
/// kPlotLabelWidth + 3 or height < 4 the panel is `height` blank lines of `width`.
std::vector<std::string> plot(const std::vector<PlotSeries>& series, const PlotOptions& opt);

}  // namespace pdr::ctl
