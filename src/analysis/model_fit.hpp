#pragma once
/// @file
/// fit_model: the process model Pm e^{-Ls} of an axis from a record of its input u and output y
/// (a step or a relay experiment run through pdrd, or any recording), by output-error least squares.
/// fit_model() runs these steps, one function each (model_fit.cpp):
///
///  1. operating point — u_0 given (FitSettings::operating_u), else u at the warm-up's end (u(0)
///     without one), and the first fitted samples' y before the input moves: the model explains the
///     deviations Δu = u − u_0 (FOPDT) or u − u_b (IPDT, u_b the input that holds y
///     still, fitted).
///  2. integral initialisation — for each dead time L on a grid over [0, max_dead_time_s], the
///     integral form of the model is linear in the other parameters and solved by least squares
///     (after Bi et al., Control Eng. Practice 7 (1999) 71, generalised from a step to any input):
///       FOPDT  T y'(t) + y(t) = y_0 + K Δu(t − L)   →  T (y(t) − y(0)) + ∫_0^t (y − y_0) = K ∫_0^{t−L} Δu
///                                                       (unknowns T, K, y_0; the integral runs over y − y(0))
///       IPDT   y'(t) = K (u(t − L) − u_b)           →  y(t) = y_0 + K ∫_0^t u(τ − L) dτ − K u_b t
///     the L with the smallest equation residual starts step 3.
///  3. output-error refinement — Levenberg–Marquardt on θ = (K, T, L, y_0) (FOPDT) or
///     (K, L, y_0, u_b) (IPDT), minimising Σ (y(k) − ŷ(k; θ))², ŷ simulated exactly at the samples
///     (control::PlantModel: ZOH with the fractional dead time of the modified z-transform; y(k)
///     answers u(k−1) at the earliest, as the controller's own model does, so whatever pdrd's CAN
///     path adds — the encoder's answer read a cycle later, a synchronous RPDO — ends up in L, where
///     the controller needs it). The Jacobian by central differences; unlike the equation-error
///     form of step 2, noise on y does not bias the result (it only widens σ).
///  4. uncertainty and quality — σ_θ = √diag(s² (JᵀJ)⁻¹), s² = RSS/(N − p) for white residuals,
///     and the sandwich (JᵀJ)⁻¹ (Σ_|l|≤M w_l Σ_k e_k e_{k+l} J_k J_{k+l}ᵀ) (JᵀJ)⁻¹ with Bartlett
///     weights w_l = 1 − |l|/(M + 1) (Newey–West) when they are coloured (the Ljung–Box test
///     below), M four times the lag at which the residuals' autocorrelation first falls into its
///     white band (at most N/4); the larger of the two is reported. A line's frequency σ is the
///     white one. NRMSE fit = 100 (1 − ‖y − ŷ‖/‖y − ȳ‖) %; the residuals' autocorrelation r(k) at
///     lags 1..20 and the Ljung–Box statistic Q = N (N + 2) Σ r(k)²/(N − k), against χ²(20)'s 95 %
///     quantile 31.41 (above it the residuals are coloured: unmodelled dynamics or disturbances).
///
/// Two additions for records of a running machine (docs/commissioning.md):
///  - periodic disturbance lines — y = ŷ(θ) + Σ_i a_i cos 2π f_i t + b_i sin 2π f_i t: the gear's
///    harmonics (or any line) fitted with the model, f_i refined by the same Levenberg–Marquardt
///    (a line entering at the valve reaches y as a sinusoid of its frequency: only its amplitude and
///    phase differ, and both are free). Given (FitSettings::lines_hz), or found in the residual of
///    a first fit without them (find_lines(): peaks of its periodogram that white noise would
///    not give) and the fit repeated with them. Without them the
///    output-error fit is biased by a disturbance that is neither white nor independent of a short
///    record (T +35 %, L −38 % on the emulator's gear).
///  - a warm-up (FitSettings::fit_from_s) — the record's first part drives the model with the
///    recorded u (the closed loop's, before the experiment) but its residuals are not counted; the
///    FOPDT gets its free response c e^{-(t − t_w)/T} from there. Then the experiment need not
///    start from a state the model knows: whatever the loop did before, y from t_w on is the
///    recorded input's response plus that one exponential, provided the warm-up is longer than L.
///
/// Experiment design matters as much as the fit: an integrating plant's operating point u_b is seen
/// only while y is still, so the record needs a still stretch before the step of at least L and
/// better twice that (K is a slope change over u_b's own error: a short still stretch multiplies
/// K's σ several times). Step 2 takes the input before the fitted part to be u_0 and step 3 takes
/// it to be u_b (or the warm-up's recorded u): they agree for a fitted part that starts at rest,
/// which is what the experiments give.
///
/// The IPDT's K is the integrator's gain (the config's gain/time_constant_s: it writes
/// time_constant_s = 1). Non-RT.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "control/design.hpp"

namespace pdr::analysis {

/// The model structure to fit.
enum class ModelStructure : std::uint8_t {
  Fopdt,  ///< K e^{-Ls}/(T s + 1): a stable axis (the manipulator's speed)
  Ipdt,   ///< K e^{-Ls}/s: an integrating one (the paper's examples (a), (b))
};
const char* to_string(ModelStructure s) noexcept;

/// A start for step 3 instead of step 2 (e.g. estimate_relay()'s relations).
struct InitialModel {
  double gain = 0.0;
  double time_constant_s = 0.0;  ///< FOPDT
  double dead_time_s = 0.0;
};

/// Options of fit_model().
struct FitSettings {
  ModelStructure structure = ModelStructure::Fopdt;
  double max_dead_time_s = 0.0;      ///< the grid of step 2 spans [0, this]; 0: a third of the record
  int dead_time_grid = 200;          ///< points of that grid
  int max_iterations = 100;          ///< step 3
  double relative_tolerance = 1e-10; ///< step 3 stops when the cost improves by less than this, relatively
  std::optional<InitialModel> initial{};  ///< given: step 2 is skipped and this starts step 3
  /// The command of the operating point, if the fitted part does not start with it (a relay record
  /// begins on one of its sides; pdrd gives its steady window's mean); else u at fit_from_s.
  std::optional<double> operating_u{};
  /// Disturbance lines fitted with the model (their starting frequencies, Hz; see the file comment).
  std::vector<double> lines_hz{};
  /// Search the residual of a first fit for further lines (at most max_lines in all).
  bool find_lines = false;
  int max_lines = 6;
  /// The warm-up: residuals count from this time on (s from the record's start; see the file comment).
  double fit_from_s = 0.0;
};

/// A periodic line fitted with the model.
struct FittedLine {
  double frequency_hz = 0.0;
  double frequency_sigma_hz = 0.0;
  double amplitude = 0.0;  ///< in y (√(a² + b²))
  bool found = false;      ///< found in the residual (not given)
};

/// Why fit_model() stopped.
enum class FitStatus : std::uint8_t {
  Converged,      ///< the cost stopped improving
  MaxIterations,  ///< max_iterations reached: the result is the best so far
  NoExcitation,   ///< u (or y) does not move: nothing to identify
  BadRecord,      ///< too short (< 20 samples), lengths differ, a value not finite, or ts_s not > 0
  Singular,       ///< JᵀJ singular: a parameter the record cannot tell apart
};
const char* to_string(FitStatus s) noexcept;

/// One parameter and its standard deviation.
struct Estimated {
  double value = 0.0;
  double sigma = 0.0;
};

/// The result.
struct ModelFit {
  FitStatus status = FitStatus::BadRecord;
  ModelStructure structure = ModelStructure::Fopdt;
  Estimated gain;           ///< K
  Estimated time_constant;  ///< T, s (FOPDT; 0 for IPDT)
  Estimated dead_time;      ///< L, s
  Estimated y0;             ///< y at the operating point
  Estimated u_bias;         ///< IPDT: u_b, the input that holds y still; FOPDT: u_0 (not fitted, σ 0)
  double initial_dead_time_s = 0.0;  ///< the L step 3 started from (step 2's, or the given one)
  int iterations = 0;
  double residual_rms = 0.0;         ///< √(RSS/N)
  double nrmse_percent = 0.0;        ///< 100 (1 − ‖y − ŷ‖/‖y − ȳ‖)
  std::vector<double> autocorrelation;  ///< residuals' r(k)/r(0), k = 1..20
  double autocorrelation_band = 0.0;    ///< 1.96/√N: a single white r(k)'s 95 % band
  double ljung_box_q = 0.0;             ///< Q over those 20 lags
  std::vector<double> y_fit;            ///< ŷ(k), lines and free response included, over the whole record
  std::vector<FittedLine> lines;        ///< the disturbance lines fitted with the model
  double fit_from_s = 0.0;              ///< the warm-up (FitSettings::fit_from_s, within the record)
  double free_response = 0.0;           ///< c of c e^{-(t − t_w)/T} (FOPDT with a warm-up)
  /// The largest ratio of the coloured-residual σ to the white one over K, T, L (1: white).
  double sigma_factor = 1.0;
  int sigma_lags = 0;                   ///< M of that sandwich

  /// Q below χ²(20)'s 95 % quantile: the residuals look white (σ is then meaningful).
  bool residuals_white() const;
  /// The fitted model as ModelSpec (IPDT: gain K, time_constant_s 1).
  control::ModelSpec model() const;
  /// "model: {kind: fopdt, gain: …, time_constant_s: …, dead_time_s: …}" with the σ as a comment.
  std::string yaml() const;
  /// A few lines for people: each parameter ± σ, the fit, the residuals' whiteness.
  std::string report() const;
};

/// Steps 1–4 of the file comment on a record sampled every ts_s: u(k) the command of cycle k, y(k)
/// the measurement read in cycle k.
ModelFit fit_model(std::span<const double> u, std::span<const double> y, double ts_s, const FitSettings& settings);

/// Periodic lines in a residual e sampled every ts_s: at most max_lines frequencies in [f_lo, f_hi]
/// whose peaks in e's zero-padded Hann periodogram stand above the median of their neighbourhood
/// on either side (±25 resolution widths df = 1/(N ts), the peak's own ±3 df and the other lines'
/// left out; the geometric mean of the two sides' medians, the floor at the peak of a spectrum
/// that slopes as a power law) by
/// kLineFloorMargin · ln(M / kLineFalseAlarm) / ln 2, M = (f_hi − f_lo)/df the independent bins
/// searched: a white bin passes with the chance (kLineFalseAlarm/M)^1.5, about 1e-6 per record for
/// M = 1000 (the margin 1.5 allows for the neighbourhood median's own uncertainty, larger near 0 Hz
/// where the neighbourhood is cut off); strongest first, each found line fitted by least squares
/// and removed before the next.
std::vector<double> find_lines(std::span<const double> e, double ts_s, double f_lo, double f_hi, int max_lines);
inline constexpr double kLineFalseAlarm = 1e-3;
inline constexpr double kLineFloorMargin = 1.5;

/// ŷ of a model for an input record (step 3's simulation), from the operating point (y0, u0).
std::vector<double> simulate_model(ModelStructure structure, double gain, double time_constant_s, double dead_time_s,
                                   double y0, double u0, std::span<const double> u, double ts_s);

}  // namespace pdr::analysis
