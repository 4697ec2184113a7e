#pragma once
/// @file
/// identify: a record of an axis' input and output → its model, the one procedure that pdrd's
/// identification experiments (app/identifier.hpp) and pdr-identify (a CSV) share, so that both give
/// the same result on the same data:
///   1. on_grid() — the samples onto an equal grid t_0 + k Ts (Ts the least-squares slope of t over
///      the samples' grid indices); a missing grid point (a cycle pdrd skipped, a record the ring
///      dropped) holds u and interpolates y, at most 1 % of them;
///   2. identify() — the output-error fit (model_fit.hpp); for a relay record its exact limit-cycle
///      relations (relay_estimate.hpp) start the fit and cross-check it.
/// Non-RT.

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "analysis/model_fit.hpp"
#include "analysis/relay_estimate.hpp"

namespace pdr::analysis {

/// Equally spaced samples of u and y.
struct IoRecord {
  std::vector<double> t, u, y;
  double ts_s = 0.0;
  std::size_t filled = 0;  ///< grid points without a sample: u held, y interpolated
};

/// Step 1 on samples at increasing times t (seconds). `time_name` names t in the messages.
/// @throws std::invalid_argument naming the sample: fewer than 20, t not increasing, two samples on
///         one grid point, a sample more than a quarter of Ts off the grid, more than 1 % filled.
IoRecord on_grid(const std::vector<double>& t, const std::vector<double>& u, const std::vector<double>& y,
                 const std::string& time_name = "t_s");

struct IdentifyOptions {
  FitSettings fit{};
  std::optional<RelaySettings> relay{};  ///< the record is a relay experiment: its relations start the fit
};

struct Identification {
  ModelFit fit;
  std::optional<RelayEstimate> relay;
  /// The relations' K, T or L more than 10 % from the fit's: reported, the fit is kept.
  bool relay_disagrees = false;
  /// A model came out (the fit converged or ran its iterations).
  bool ok() const;
  std::string report() const;
};

/// Step 2: the fit of the record (a relay record: started from its relations, else from the
/// integral method).
Identification identify(const IoRecord& record, const IdentifyOptions& options);

}  // namespace pdr::analysis
