#pragma once
/// @file
/// pdr-identify's work: a record of an axis' input and output (pdrd --trace, pdrctl record, or any
/// CSV with a header) → the model fit (analysis/model_fit.hpp), from a step or a relay experiment
/// (analysis/relay_estimate.hpp), its report, its model: YAML block, and a plot of the data with
/// the fitted response. Non-RT.

#include <array>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "analysis/identification.hpp"
#include "analysis/robust_tuning.hpp"

namespace pdr::sim {

/// A record that cannot be read; the message names the file, the line and the column.
class RecordError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Which columns hold time, input and output, and which stretch of the record to use.
struct RecordColumns {
  std::string time = "t_s";
  std::string input = "u";
  std::string output = "y";
  double from_s = -1e300;  ///< rows with t < from_s are left out
  double to_s = 1e300;     ///< rows with t > to_s are left out
};

using analysis::IoRecord;
using analysis::IdentifyOptions;
using analysis::Identification;
using analysis::identify;

/// Reads `path`. The sample time is the median spacing of t; a row off the grid by more than a
/// quarter of it is an error, a missing grid point is filled (at most 1 % of them).
/// @throws RecordError.
IoRecord read_record(const std::string& path, const RecordColumns& columns);

/// A command line pdr-identify refuses; the message says what was wrong.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// pdr-identify's command line, parsed (identify_main.cpp prints kIdentifyUsage).
struct IdentifyCommand {
  std::string record_path, plot, yaml, tune;
  std::vector<std::string> tune_overrides;  ///< --set KEY=VALUE on --tune's config
  /// --tuning TAU,SIGMA,A,B: the running controller's τ, σ and Q instead of the config's (after
  /// pdrd's retuner or a reload changed them; applied after the config is loaded and validated).
  std::optional<std::array<double, 4>> tuning;
  RecordColumns columns;
  IdentifyOptions options;  ///< --lines auto unless told otherwise: the fit pdrd runs
  analysis::LambdaSettings lambda;
  bool help = false;
};
extern const char* const kIdentifyUsage;
/// The arguments after the program's name (pdrd's `identification` reply spells its offline
/// command in them). @throws UsageError.
IdentifyCommand parse_identify_command(const std::vector<std::string>& args);

/// PNG: y and the fitted ŷ over t (top), u (bottom), the model and its fit in the title.
/// @throws PlotError.
void write_identification_plot(const std::string& png_path, const std::string& title, const IoRecord& record,
                               const Identification& id);

}  // namespace pdr::sim
