#pragma once
/// @file
/// ReferenceSchedule: the set-point r of the diagram, one block for the daemon's loop and the
/// simulator, so that pdr-sim predicts exactly the r(k) that pdrd applies.
///
///   r(k) = v_i for k_i <= k < k_{i+1},  r(k) = 0 for k < k_0,   k_i = ⌈t_i/Ts - 1e-9⌉
///
/// (a step given at a sample instant lands on that sample despite rounding in t/Ts). Sample k is
/// the cycle k Ts after the start of the loop (the daemon: its cycle grid; skipped cycles are
/// skipped samples).
///
/// Ports: k (samples since start) → r (plant-output units, rad/s for the manipulator).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace pdr::control {

class ReferenceSchedule {
 public:
  /// r = value from at_s on (until the next step).
  struct Step {
    double at_s = 0.0;   ///< start time, s from the loop's start (>= 0)
    double value = 0.0;  ///< set point, plant-output units
  };
  struct Params {
    std::vector<Step> steps{{0.0, 0.0}};  ///< ascending at_s, at least one
    double ts_s = 1e-3;                   ///< sample time
  };

  /// The first sample at or after t_s: ⌈t_s/Ts - 1e-9⌉ (metric windows use the same rule).
  static std::int64_t first_sample_at(double t_s, double ts_s) noexcept;

  ReferenceSchedule() = default;
  /// Non-RT. @throws std::invalid_argument for no steps, a non-finite or negative time, a
  /// non-finite value, times that do not increase, or ts_s <= 0.
  explicit ReferenceSchedule(const Params& params);

  /// r(k) for a non-decreasing k (the loop's cycles, the simulator's samples). RT-safe: wait-free
  /// (amortized O(1): it walks forward over the steps it passed).
  double at(std::int64_t k) noexcept {
    while (next_ < k_.size() && k >= k_[next_]) r_ = value_[next_++];
    return r_;
  }
  /// Back to k = 0. RT-safe: wait-free.
  void reset() noexcept {
    next_ = 0;
    r_ = 0.0;
  }
  /// r at time t_s, for any t_s (reports, tests). Non-RT.
  double value_at(double t_s) const noexcept;
  const Params& params() const noexcept { return p_; }

 private:
  Params p_{};
  std::vector<std::int64_t> k_;  ///< first sample of each step
  std::vector<double> value_;    ///< its value
  std::size_t next_ = 0;
  double r_ = 0.0;
};

}  // namespace pdr::control
