#pragma once
/// @file
/// Disturbance: the deterministic test signal D of Figs. 1–2, added at the plant input
/// (the simulator and the plant emulator apply u + d). No I/O, no clock.
///
///   d(k) = Σ_i A_i sin(2π f_i k Ts + φ_i)          harmonics (the periodic part D_f)
///        + Σ_{j: t_j <= k Ts} s_j                   load steps
///        + x(k)                                    band-limited noise
///
///   Harmonics: recursive complex oscillators z_i(k+1) = z_i(k) e^{j 2π f_i Ts}, d_i = Im z_i,
///   re-seeded exactly from sin/cos every kReseedSamples samples, so neither amplitude nor phase
///   drifts (a few ns per harmonic and sample instead of a sin call).
///   Noise: AR(1), x(k+1) = a x(k) + sqrt(1 - a²) rms n(k+1), a = exp(-2π f_b Ts), x(0) = rms n(0):
///   stationary from the first sample with RMS exactly `rms` and a -3 dB corner near f_b.
///   n(k) is standard normal from std::mt19937_64(seed) and our own Box–Muller transform, so a
///   seed gives the same sequence with every standard library (std::normal_distribution does not).

#include <cstddef>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace pdr::plant {

/// The disturbance generator d(k) of the file comment: harmonics + steps + AR(1) noise.
class Disturbance {
 public:
  /// A sin(2π f t + φ).
  struct Harmonic {
    double amplitude = 0.0;     ///< A, plant-input units (>= 0; use φ = π for a sign flip)
    double frequency_hz = 0.0;  ///< f, in (0, Nyquist)
    double phase_rad = 0.0;     ///< φ
    double from_s = 0.0;        ///< active on [from_s, to_s) (a speed change, a gear engaged)
    double to_s = std::numeric_limits<double>::infinity();  ///< end of the active window
  };
  /// A load step of `value` from `at_s` on (steps add up).
  struct Step {
    double at_s = 0.0;   ///< start time, s (>= 0); lands on the first sample with k Ts >= at_s
    double value = 0.0;  ///< plant-input units
  };
  /// AR(1) band-limited Gaussian noise; rms = 0 turns it off.
  struct Noise {
    double rms = 0.0;           ///< stationary RMS, plant-input units
    double bandwidth_hz = 1.0;  ///< f_b of a = exp(-2π f_b Ts), > 0
    std::uint64_t seed = 1;     ///< std::mt19937_64 seed
  };
  /// Everything the generator is made from (validated by the constructor).
  struct Params {
    std::vector<Harmonic> harmonics;  ///< any number, summed
    std::vector<Step> steps;          ///< any order, summed once started
    Noise noise;                      ///< off when rms = 0
    double ts_s = 1e-3;  ///< sample time
  };
  /// The parts of the last sample returned by step().
  struct Parts {
    double periodic = 0.0;  ///< Σ harmonics
    double steps = 0.0;     ///< Σ started steps
    double noise = 0.0;     ///< x(k)
  };

  /// Re-seed period of the oscillators, in samples.
  static constexpr std::int64_t kReseedSamples = 4096;

  /// Validates and sizes everything. Non-RT.
  /// @throws std::invalid_argument naming the parameter (ts_s <= 0, a negative or non-finite
  ///         amplitude, a frequency outside (0, 1/(2 Ts)), a non-finite step, rms < 0, f_b <= 0).
  explicit Disturbance(const Params& params);

  /// d(k) for the current sample k (starting at k = 0, t = 0), then advances to k + 1.
  /// RT-safe: wait-free, no allocation.
  double step() noexcept;
  /// Back to k = 0 with the noise generator re-seeded: the same sequence again. RT-safe: wait-free.
  void reset() noexcept;

  /// The next sample index k.
  std::int64_t sample() const noexcept { return k_; }
  /// The parts of the last d returned.
  const Parts& parts() const noexcept { return parts_; }
  /// The validated parameters.
  const Params& params() const noexcept { return p_; }
  /// a of the AR(1) noise.
  double noise_pole() const noexcept { return a_; }

  /// Σ_i A_i sin(2π f_i t + φ_i) evaluated directly with std::sin (reference for tests). Non-RT.
  static double periodic_reference(const Params& params, double t_s);

 private:
  void reseed() noexcept;
  double normal() noexcept;

  Params p_;
  std::vector<double> z_re_, z_im_;      ///< A e^{jθ_i(k)}
  std::vector<double> rot_re_, rot_im_;  ///< e^{j 2π f_i Ts}
  std::vector<std::int64_t> from_k_, to_k_;  ///< active window of each harmonic, in samples
  std::vector<std::int64_t> step_k_;     ///< sample at which each step starts, ascending
  std::vector<double> step_value_;
  std::size_t next_step_ = 0;
  double step_sum_ = 0.0;
  std::int64_t k_ = 0;
  std::int64_t next_reseed_ = 0;
  double a_ = 0.0, c_ = 0.0;  ///< x(k+1) = a x(k) + c n(k+1)
  double x_ = 0.0;
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
  Parts parts_{};
};

}  // namespace pdr::plant
