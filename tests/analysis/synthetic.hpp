#pragma once
/// @file
/// Test signals with known truth for the analysis tests: sums of sinusoids, white Gaussian noise and
/// band-limited (AR(1)) Gaussian noise, all from a fixed, logged seed. Non-RT (test support).

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace pdr::analysis::test {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// One sinusoid A sin(2π f t + φ).
struct Tone {
  double frequency_hz = 0.0;
  double amplitude = 0.0;
  double phase_rad = 0.0;
};

/// Σ_i A_i sin(2π f_i t + φ_i) at t = k / rate_hz.
inline double tones_at(const std::vector<Tone>& tones, double t_s) {
  double v = 0.0;
  for (const Tone& s : tones) v += s.amplitude * std::sin(kTwoPi * s.frequency_hz * t_s + s.phase_rad);
  return v;
}

/// Gaussian noise of standard deviation `sd`: white, or AR(1) x(k) = a x(k-1) + w(k) with
/// a = exp(-2π bandwidth/rate) (a first-order low-pass of corner `bandwidth_hz`), scaled so that
/// its stationary standard deviation is `sd` (var w = sd² (1 - a²)) and started in steady state.
class Noise {
 public:
  /// bandwidth_hz <= 0: white.
  Noise(std::uint64_t seed, double sd, double rate_hz, double bandwidth_hz = 0.0)
      : rng_(seed), sd_(sd), a_(bandwidth_hz > 0.0 ? std::exp(-kTwoPi * bandwidth_hz / rate_hz) : 0.0) {
    state_ = sd_ * normal_(rng_);
  }
  double next() {
    if (a_ == 0.0) return sd_ * normal_(rng_);
    state_ = a_ * state_ + sd_ * std::sqrt(1.0 - a_ * a_) * normal_(rng_);
    return state_;
  }
  /// The AR(1) pole a (0 for white noise).
  double pole() const { return a_; }
  /// Two-sided power spectral density at f, in "white variance per sample" units (the variance a
  /// white noise would need to have the same density): sd² (1 - a²) / |1 - a e^{-jω}|².
  double level_at(double f_hz, double rate_hz) const {
    const double w = kTwoPi * f_hz / rate_hz;
    return sd_ * sd_ * (1.0 - a_ * a_) / (1.0 - 2.0 * a_ * std::cos(w) + a_ * a_);
  }

 private:
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double sd_;
  double a_;
  double state_ = 0.0;
};

/// n samples of tones + noise at rate_hz (noise may be null).
inline std::vector<double> make_signal(const std::vector<Tone>& tones, std::size_t n, double rate_hz, Noise* noise) {
  std::vector<double> x(n);
  for (std::size_t k = 0; k < n; ++k)
    x[k] = tones_at(tones, static_cast<double>(k) / rate_hz) + (noise ? noise->next() : 0.0);
  return x;
}

/// "seed N" for failure messages.
inline std::string seed_note(std::uint64_t seed) { return "seed " + std::to_string(seed); }

}  // namespace pdr::analysis::test
