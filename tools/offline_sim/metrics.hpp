#pragma once
/// @file
/// Tracking metrics of r - y, accumulated online (no stored history), as in Table 1 of the paper:
///
///   ISE  = Σ_{from <= t_k < to} e(t_k)² Ts
///   IAE  = Σ_{from <= t_k < to} |e(t_k)| Ts
///   ITAE = Σ_{from <= t_k < to} (t_k - from) |e(t_k)| Ts         (rectangle rule, t_k = k Ts)
///   ripple_rms    = sqrt(mean of e² over steady_from <= t_k < end)  (includes any offset)
///   ripple_halfpp = (max e - min e)/2 over the same samples
///   ripple_mean   = mean of e over the same samples (the steady offset)

#include <cstddef>
#include <cstdint>

namespace pdr::sim {

/// The result of a MetricsAccumulator.
struct Metrics {
  double ise = 0.0;            ///< (units)² s
  double iae = 0.0;            ///< units s
  double itae = 0.0;           ///< units s²
  double ripple_rms = 0.0;     ///< units
  double ripple_halfpp = 0.0;  ///< units
  double ripple_mean = 0.0;    ///< units
  std::size_t window_samples = 0;  ///< samples in [from, to)
  std::size_t steady_samples = 0;  ///< samples in [steady_from, end)
};

/// Accumulates Metrics sample by sample, in O(1) memory.
class MetricsAccumulator {
 public:
  /// Sample time and windows, in seconds.
  struct Params {
    double ts_s = 1e-3;          ///< Ts
    double from_s = 0.0;         ///< ISE/IAE/ITAE window [from_s, to_s)
    double to_s = 0.0;
    double steady_from_s = 0.0;  ///< ripple window [steady_from_s, last sample]
  };

  /// @throws std::invalid_argument for ts_s <= 0, to_s < from_s or negative times. Non-RT.
  explicit MetricsAccumulator(const Params& params);

  /// Adds e = r - y of sample k (t_k = k Ts). Samples may come in any order, each once.
  /// RT-safe: wait-free.
  void add(std::int64_t k, double e) noexcept {
    if (k >= k_from_ && k < k_to_) {
      const double a = e < 0.0 ? -e : e;
      ise_ += e * e;
      iae_ += a;
      itae_ += (static_cast<double>(k) * p_.ts_s - p_.from_s) * a;
      ++n_window_;
    }
    if (k >= k_steady_) {
      sum_ += e;
      sum2_ += e * e;
      if (e < min_) min_ = e;
      if (e > max_) max_ = e;
      ++n_steady_;
    }
  }

  /// The metrics so far. Non-RT.
  Metrics result() const;

  /// First sample index k with k Ts >= t_s (t_s given at a sample instant is that sample). Non-RT.
  static std::int64_t first_sample_at(double t_s, double ts_s);

 private:
  Params p_;
  std::int64_t k_from_ = 0, k_to_ = 0, k_steady_ = 0;
  double ise_ = 0.0, iae_ = 0.0, itae_ = 0.0;
  double sum_ = 0.0, sum2_ = 0.0;
  double min_, max_;
  std::size_t n_window_ = 0, n_steady_ = 0;
};

}  // namespace pdr::sim
