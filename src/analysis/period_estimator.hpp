#pragma once
/// @file
/// PeriodEstimator: finds the periodic lines of the observer error e and the τ, σ that reject them.
/// analyze() runs these steps, one function each (period_estimator.cpp):
///
///  1. detect_lines — Welch PSD (Hann, 50 % overlap). A line is a local maximum that stands
///     `line_threshold` times above the local noise floor (running median over ±12 bins, the
///     line's own ±2 bins and the peak bins ±1 of the other lines found left out, iterated; the
///     geometric mean of the left and right medians where both exist) and above `line_relative`
///     times the largest line — not the paper's single fixed threshold of eq. (20), which picks
///     random peaks.
///  2. refine_lines — sub-bin refinement of each line on a 4× zero-padded Hann periodogram of the
///     whole window (parabolic interpolation of the log magnitude); maxima within 2 Welch bins
///     are one line.
///  3. find_fundamental — f0 = the largest frequency that explains every strong line
///     (2 line_threshold, within 20 dB of the largest) as a harmonic h_i f0 (a tolerant GCD: the
///     fundamental itself may be missing; a strongest line with < 2.5 periods in the window:
///     None); then fit_fundamental — a joint least-squares fit of Σ_h a_h cos(2π h f0 t) +
///     b_h sin(2π h f0 t) to the window (variable projection, golden-section search on f0), σ_f0
///     from the per-harmonic noise floors. Every strong line must then lie within 8 of its own σ
///     (+ 0.02/W) of h_i f0, else the lines share no period (step 4, J(τ)).
///  4. tau_of_fundamental — τ by eq. (26) with the smallest k: L + τ = k/f0; or fit_tau, when the
///     lines share no period or that τ exceeds the buffer: τ minimizing
///     J(τ) = Σ_i P_i |1 - e^{-j2πf_i(L+τ)}|². σ = (L + τ)/2, eq. (32).
///  5. Confidence: the residual a period error leaves at the highest harmonic,
///     r = 2π h_max k (2 σ_f0)/f0 (the period must be known to ≈ 2e-4 for (a), 3e-3 for (c): docs/derivation.md §8.7), against
///     `residual_target`: confidence = clamp(1 - r/target, 0, 1); 0 when no line is strong.
///     Fitted: the worst line's r = 2π (L + τ) 2σ_i the same way, and 1 - J/(j_max ΣP),
///     whichever is lower.
/// Non-RT (the daemon's supervisor; synchronous in pdr-sim).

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
  /// The knobs (config: controller.retuner.*); each default here and nowhere else.
  struct Params {
    double segment_s = 20.0;          ///< Welch segment length
    double min_frequency_hz = 0.05;   ///< lines below are ignored (slow drift, the C loop's band)
    double max_frequency_hz = 0.0;    ///< lines above are ignored; 0: 0.4 × the analysis rate
    double line_threshold = 10.0;     ///< peak / local floor
    double line_relative = 1e-3;      ///< peak / largest peak (power)
    int max_harmonic = 40;            ///< largest harmonic number accepted
    double residual_target = 0.05;    ///< acceptable residual at the highest harmonic
    double j_max = 0.1;               ///< largest J(τ)/Σ P_i accepted for a Fitted τ
    double min_periodic_fraction = 0.1;  ///< below: the periodic part is "gone" (a line explains > 10 % of e)
  };

  /// What the loop it serves fixes: the rate of its input, the window, the model's L and the τ
  /// range the controller's buffers hold (the Retuner derives these from the design).
  struct Setup {
    double rate_hz = 25.0;        ///< sample rate of the (decimated) input
    double max_window_s = 120.0;  ///< longest window analysed (sizes the periodogram)
    double dead_time_s = 0.0;     ///< the model's L
    double tau_min_s = 1e-3;      ///< smallest τ (one controller sample)
    double tau_max_s = 10.0;      ///< largest τ the controller's buffer holds
  };

  /// Plans the FFTs. @throws std::invalid_argument for inconsistent params.
  PeriodEstimator(const Params& params, const Setup& setup);

  /// Analyses a window x (oldest first) of the decimated e.
  Estimate analyze(std::span<const double> x);

  const Params& params() const noexcept { return p_; }
  const Setup& setup() const noexcept { return s_; }
  /// max_frequency_hz as used (0 resolved to 0.4 × rate).
  double max_frequency_hz() const noexcept { return max_frequency_hz_; }

  /// Residual sum of squares of the best harmonic fit at f0 (exposed for tests and the retuner).
  double harmonic_residual(std::span<const double> x, double f0_hz, const std::vector<int>& harmonics) const;

 private:
  /// The fundamental of step 3, once fitted.
  struct Fundamental {
    double f0_hz = 0.0;
    double sd_hz = 0.0;
    int h_max = 0;
    double residual = 0.0;  ///< residual sum of squares of the fit
  };

  std::vector<Line> detect_lines(std::span<const double> x);
  std::vector<Line> refine_lines(std::span<const double> x, const std::vector<std::pair<long, double>>& candidates);
  double tolerant_gcd(const std::vector<Line>& lines, double window_s, int& divisor) const;
  Fundamental fit_fundamental(std::span<const double> x, std::vector<Line>& lines) const;
  Estimate& fit_tau(Estimate& est, std::span<const double> x, const std::string& why) const;
  double harmonic_fit(std::span<const double> x, double f0_hz, const std::vector<int>& harmonics,
                      std::vector<double>* amplitudes) const;
  bool strong(const Line& l, double largest_power) const noexcept;

  Params p_;
  Setup s_;
  double max_frequency_hz_ = 0.0;
  WelchSpectrum welch_;
  Periodogram periodogram_;
  std::vector<double> psd_, magnitude_;
};

}  // namespace pdr::analysis
