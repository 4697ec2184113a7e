#pragma once
/// @file
/// PeriodEstimator: finds the periodic lines of the observer error e and the τ, σ that reject them.
///
///  1. Welch PSD (Hann, 50 % overlap). A line is a local maximum that stands `line_threshold`
///     times above the local noise floor (running median over ±12 bins, the line's own ±2 bins
///     and the peak bins ±1 of the other lines found left out, iterated; the geometric mean of
///     the left and right medians where both exist) and above `line_relative` times the largest
///     line — not the paper's single fixed threshold of eq. (20), which picks random peaks.
///  2. Sub-bin refinement of each line on a zero-padded Hann periodogram of the whole window
///     (parabolic interpolation of the log magnitude).
///  3. Fundamental f0 = the largest frequency that explains every strong line (2 line_threshold)
///     as a harmonic h_i f0 (a tolerant GCD; the fundamental itself may be missing; a strongest
///     line with < 2.5 periods in the window: None), then refined by a joint
///     least-squares fit of Σ_h a_h cos(2π h f0 t) + b_h sin(2π h f0 t) to the window (variable
///     projection, golden-section search on f0). σ_f0 from the curvature of the residual. Every
///     strong line must then lie within 8 of its own σ (+ 0.02/W) of h_i f0, else the lines share
///     no period (step 4, J(τ)).
///  4. τ by eq. (26) with the smallest k: L + τ = k/f0; or, when the lines share no period or
///     that τ exceeds the buffer, τ minimizing J(τ) = Σ_i P_i |1 - e^{-j2πf_i(L+τ)}|².
///     σ = (L + τ)/2, eq. (32).
///  5. Confidence: the residual a period error leaves at the highest harmonic,
///     r = 2π h_max k (2 σ_f0)/f0 (NOTES.md: the period must be known to 1e-3..1e-4), against
///     `residual_target`: confidence = clamp(1 - r/target, 0, 1); 0 when no line is strong.
///     Fitted: the worst line's r = 2π (L + τ) 2σ_i the same way, and 1 - J/(j_max ΣP),
///     whichever is lower.
/// Non-RT (analysis thread; synchronous in pdr-sim).

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "analysis/spectrum.hpp"

namespace pdr::analysis {

/// One spectral line.
struct Line {
  double frequency_hz = 0.0;  ///< refined frequency
  double power = 0.0;         ///< Welch PSD at the peak
  double snr = 0.0;           ///< peak / local noise floor
  int harmonic = 0;           ///< h_i with f_i ≈ h_i f0 (0: not a harmonic)
  double amplitude = 0.0;     ///< fitted amplitude of harmonic h_i (Harmonic estimates)
  double floor = 0.0;         ///< local noise floor (Welch power, ≈ white variance per sample)
};

/// The outcome of one analysis.
struct Estimate {
  enum class Kind {
    None,      ///< no periodic part found (or no τ fits)
    Harmonic,  ///< lines are harmonics of f0; τ from eq. (26)
    Fitted,    ///< no common period (or τ beyond the buffer): τ minimizes J(τ)
  };
  Kind kind = Kind::None;
  std::vector<Line> lines;
  double f0_hz = 0.0;
  double f0_sd_hz = 0.0;            ///< one standard deviation of f0
  double periodic_fraction = 0.0;   ///< variance of e explained by the harmonic fit
  int k = 0;                        ///< L + τ = k / f0
  double tau_s = 0.0;
  double sigma_s = 0.0;
  double j_normalized = 0.0;        ///< J(τ)/Σ P_i (0..4), for Fitted
  double predicted_residual = 1.0;  ///< residual at the highest line left by the estimate's error
  double confidence = 0.0;          ///< 0..1
  std::string reason;               ///< why None, or how the estimate was obtained
};

class PeriodEstimator {
 public:
  struct Params {
    double rate_hz = 25.0;            ///< sample rate of the (decimated) input
    double segment_s = 20.0;          ///< Welch segment length
    double max_window_s = 120.0;      ///< longest window analysed (sizes the periodogram)
    double min_frequency_hz = 0.05;   ///< lines below are ignored (slow drift, the C loop's band)
    double max_frequency_hz = 10.0;   ///< lines above are ignored (<= 0.45 rate)
    double line_threshold = 10.0;     ///< peak / local floor
    double line_relative = 1e-3;      ///< peak / largest peak (power)
    int max_harmonic = 40;            ///< largest harmonic number accepted
    double dead_time_s = 0.0;         ///< the model's L
    double tau_min_s = 1e-3;          ///< smallest τ (one controller sample)
    double tau_max_s = 10.0;          ///< largest τ the controller's buffer holds
    double residual_target = 0.05;    ///< acceptable residual at the highest harmonic
    double j_max = 0.1;               ///< largest J(τ)/Σ P_i accepted for a Fitted τ
    double min_periodic_fraction = 0.1;  ///< below: the periodic part is "gone" (a line explains > 10 % of e)
  };

  /// Plans the FFTs. @throws std::invalid_argument for inconsistent params.
  explicit PeriodEstimator(const Params& p);

  /// Analyses a window x (oldest first) of the decimated e.
  Estimate analyze(std::span<const double> x);

  const Params& params() const noexcept { return p_; }

  /// Residual sum of squares of the best harmonic fit at f0 (exposed for tests).
  double harmonic_residual(std::span<const double> x, double f0_hz, const std::vector<int>& harmonics) const;

 private:
  std::vector<Line> detect_lines(std::span<const double> x);
  double harmonic_fit(std::span<const double> x, double f0_hz, const std::vector<int>& harmonics,
                      std::vector<double>* amplitudes) const;
  Params p_;
  WelchSpectrum welch_;
  Periodogram periodogram_;
  std::vector<double> psd_, magnitude_, floor_;
};

}  // namespace pdr::analysis
