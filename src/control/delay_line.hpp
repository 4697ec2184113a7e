#pragma once
/// @file
/// DelayLine: the pure delays of Fig. 2 (e^{-τs}, the comb's e^{-2σs}, e^{-Ls} inside M's Z(s)).
///
///   e^{-Ds}, D = (n + α) Ts, 0 <= α < 1  -->  H(z) = (1 - α) z^{-n} + α z^{-(n+1)}
///   difference equation:  y(k) = (1 - α) x(k - n) + α x(k - n - 1)      (linear interpolation)
///
/// A ring buffer sized once, at construction, for the largest delay it will ever be read at;
/// several taps can be read from one line (Y3 and the U2 path's shortened tap share e's history).

#include <complex>
#include <cstddef>
#include <vector>

#include "common/assert.hpp"

namespace pdr::control {

class DelayLine {
 public:
  struct Params {
    double max_delay_s = 0.0;  ///< largest delay any tap will be read at
    double ts_s = 0.0;         ///< sample time
  };

  DelayLine() = default;
  /// Allocates the buffer (Non-RT).
  /// @throws std::invalid_argument for ts_s <= 0, max_delay_s < 0 or a buffer over 2^26 samples.
  explicit DelayLine(const Params& params);

  /// Appends x(k). RT-safe: wait-free.
  void push(double x) noexcept {
    head_ = (head_ + 1) & mask_;
    buf_[head_] = x;
  }
  /// x(k - i) for a whole i in [0, capacity). RT-safe: wait-free.
  double tap(std::size_t i) const noexcept {
    PDR_ASSERT(i <= mask_);
    return buf_[(head_ - i) & mask_];
  }
  /// x(k - D/Ts) with linear interpolation; delay_samples in [0, max_delay_samples()]
  /// (the caller validates it; out-of-range is a developer error). RT-safe: wait-free.
  double read(double delay_samples) const noexcept {
    PDR_ASSERT(delay_samples >= 0.0 && delay_samples <= max_delay_samples());
    const auto n = static_cast<std::size_t>(delay_samples);
    const double alpha = delay_samples - static_cast<double>(n);
    return (1.0 - alpha) * tap(n) + alpha * tap(n + 1);
  }
  /// Fills the history with zeros. RT-safe: wait-free (touches preallocated memory only).
  void reset() noexcept;
  /// Largest delay, in samples, that read() accepts.
  double max_delay_samples() const noexcept { return static_cast<double>(mask_) - 1.0; }
  double ts_s() const noexcept { return params_.ts_s; }

  /// H(e^{jωTs}) of a read at delay_samples (Non-RT helper for certificates and tests).
  static std::complex<double> frequency_response(double delay_samples, double omega_rad_s, double ts_s);

 private:
  Params params_{};
  std::vector<double> buf_{0.0, 0.0};
  std::size_t mask_ = 1;
  std::size_t head_ = 0;
};

}  // namespace pdr::control
