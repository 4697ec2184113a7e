#pragma once
/// @file
/// Decimator: anti-aliased down-sampling of the observer error e before spectral analysis.
///
///   h[i] = windowed sinc (Blackman), cutoff f_c = 0.8 · f_s,out / 2, length 28 D + 1
///   y(m) = Σ_i h[i] x(mD - i)          computed only every D-th input sample
///
/// DC gain 1; -6 dB at f_c; within 0.5 % up to 0.3 f_s,out; ≥ 70 dB stop band beyond f_s,out / 2
/// (Blackman's transition ≈ 5.5/(28 D) cycles per input sample, centred on f_c), so nothing aliases
/// into the analysed band. Group delay 14 D input samples. Non-RT (analysis thread), but
/// allocation-free after construction so the simulator can call it per sample.

#include <cstddef>
#include <vector>

namespace pdr::analysis {

class Decimator {
 public:
  struct Params {
    int factor = 1;             ///< D >= 1 (1: pass-through)
    double input_rate_hz = 0.0; ///< rate of x
  };

  /// @throws std::invalid_argument for D < 1 or a non-positive rate.
  explicit Decimator(const Params& p);

  /// Feeds x(k); returns true and writes y(m) when an output sample is due.
  bool push(double x, double& y) noexcept;
  void reset() noexcept;
  double output_rate_hz() const noexcept { return p_.input_rate_hz / p_.factor; }
  /// Group delay of the filter in input samples ((length - 1)/2).
  double delay_samples() const noexcept { return 0.5 * static_cast<double>(h_.size() - 1); }
  const std::vector<double>& taps() const noexcept { return h_; }

 private:
  Params p_;
  std::vector<double> h_;
  std::vector<double> x_;  // ring of the last h_.size() inputs
  std::size_t head_ = 0;
  int phase_ = 0;
};

}  // namespace pdr::analysis
