#pragma once
/// @file
/// estimate_relay: a FOPDT model K e^{-Ls}/(Ts + 1) from a relay-feedback record (control/
/// relay_feedback.hpp) by the exact limit-cycle relations, not the describing function (which at
/// L/T ≈ 1 is about 11 % off in the ultimate gain and makes T about 17 % short for a symmetric
/// ideal relay, 15 % for the asymmetric one with hysteresis of RelayEstimateTest). The result starts
/// fit_model()'s output-error refinement on the same record, and is its cross-check.
/// estimate_relay() runs these steps, one function each (relay_estimate.cpp):
///
///  1. operating point — (u_0, y_0): the relay's centre and the mean of y while u stays within half a
///     side of u_0 before the relay starts (at least 10 samples, or NoOperatingPoint);
///     deviations Δu, Δy from there. The relay's sides Δu = +h, −l; its thresholds in Δy
///     y_up = y_r − y_0 + ε (high → low), y_dn = y_r − y_0 − ε (low → high).
///  2. cycles — the switches of u; the first `skip_cycles` periods are the start's transient; each
///     later period (low → high to low → high) gives t_on, t_off and the extremes y_max, y_min of Δy
///     (the corner of two arcs fitted around each extreme over ±5 % of the period — a FOPDT's
///     output turns with a corner — not the noisiest sample).
///  3. K — over those whole periods, K = mean Δy / mean Δu (exact in periodic steady state for any
///     stable linear plant; it needs h ≠ l).
///  4. T and L — after a switch the output goes on for L towards the old side, then turns: with
///     x = e^{-L/T},
///       y_max = K h − (K h − y_up) x,   y_min = −K l + (y_dn + K l) x
///       t_on  = L + T ln((K h − y_min)/(K h − y_up)),   t_off = L + T ln((y_max + K l)/(y_dn + K l))
///     x from the two extremes (their mean), T from the two half-periods (their mean), L = −T ln x.
///     For a symmetric ideal relay these are Luyben's a = K d (1 − x), P_u/2 = L + T ln(2 − x).
/// The relations hold for the continuous relay; a sampled one switches up to a sample after the
/// crossing, and noise switches it early: the output-error fit on the actual u has neither error.
/// Non-RT.

#include <cstdint>
#include <span>
#include <string>

namespace pdr::analysis {

/// What the relay was (control::RelayFeedback::Params in output terms).
struct RelaySettings {
  double u0 = 0.0;
  double d_high = 1.0;
  double d_low = 1.0;
  double hysteresis = 0.0;
  double y_ref = 0.0;
  int skip_cycles = 2;  ///< periods left out at the start (the transient into the limit cycle)
};

enum class RelayStatus : std::uint8_t {
  Ok,
  TooFewCycles,   ///< fewer than 2 whole periods after skip_cycles
  Symmetric,      ///< d_high = d_low: K cannot be had from the relay
  NotFopdt,       ///< the relations have no solution (x outside (0, 1), T <= 0): not a FOPDT's cycle
  BadRecord,      ///< lengths differ, non-finite values, ts_s not > 0
  NoOperatingPoint,  ///< fewer than 10 samples at u0 before the relay's first side: y0 unknown
};
const char* to_string(RelayStatus s) noexcept;

struct RelayEstimate {
  RelayStatus status = RelayStatus::BadRecord;
  int cycles = 0;             ///< whole periods used
  double period_s = 0.0;      ///< P_u, the mean
  double t_on_s = 0.0, t_off_s = 0.0;
  double y_max = 0.0, y_min = 0.0;  ///< Δy extremes, means over the periods
  double y0 = 0.0;
  double gain = 0.0, time_constant_s = 0.0, dead_time_s = 0.0;
  /// One line: P_u, the sides, K, T, L.
  std::string report() const;
};

/// Steps 1–4 on a record sampled every ts_s (u(k) the relay's output in cycle k, y(k) its input).
RelayEstimate estimate_relay(std::span<const double> u, std::span<const double> y, double ts_s,
                             const RelaySettings& relay);

}  // namespace pdr::analysis
