#pragma once
/// @file
/// PNG plots of simulation runs in the style of the paper's Figs. 6, 9 and 12: top panel r and y
/// of every run, bottom panel u. Drawn by gnuplot (Debian package gnuplot-nox; pngcairo when the
/// build has it, else png) fed a script on a pipe and the data in a temporary file. Non-RT.

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "config/scenario.hpp"
#include "offline_sim/simulation.hpp"

namespace pdr::sim {

/// gnuplot is missing or failed.
class PlotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Most points per curve a plot gets; traces are subsampled down to it.
inline constexpr std::size_t kMaxPlotPoints = 20000;

/// Full path of the gnuplot executable on PATH, or "" if there is none.
std::string find_gnuplot();

/// @throws PlotError naming the Debian package if gnuplot is not on PATH.
void require_gnuplot();

/// A gnuplot single-quoted string ('' stands for one quote), for titles and paths in a body.
std::string gp_quote(std::string_view s);
/// `v` appended to gnuplot data text (8 significant digits).
void append_number(std::string& out, double v);

/// What a run_gnuplot() body writes where its data file goes.
inline constexpr const char* kPlotData = "@@PDR_DATA@@";

/// Runs gnuplot on `body` (plot commands that name their data file kPlotData) after the terminal,
/// output and style lines, with `data_text` in a temporary file in its place; checks that the PNG
/// was written.
/// @throws PlotError if gnuplot is missing or fails.
void run_gnuplot(const std::string& png_path, const std::string& body, const std::string& data_text);

/// Writes the PNG. Runs without a trace and refused runs are left out.
/// @throws PlotError if gnuplot is missing, fails, or no run has a trace.
void write_plot(const std::string& png_path, const config::Scenario& scenario, const std::vector<RunResult>& runs);

}  // namespace pdr::sim
