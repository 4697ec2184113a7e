#pragma once
/// @file
/// RelayFeedback: the relay of a relay-feedback experiment (Åström & Hägglund 1984), in place of the
/// controller: it drives the axis into a limit cycle around the reference y_r, whose period and
/// amplitude give the model (analysis/relay_estimate.hpp).
///
///   e = y_r − y
///   u = u_0 + d_high   when e > ε, or e ≥ −ε and the relay was high      (hysteresis ε ≥ 0)
///   u = u_0 − d_low    when e < −ε, or e ≤ ε and the relay was low
///
/// An asymmetric relay (d_high ≠ d_low) makes the mean of u differ from u_0, so that the static
/// gain K = (ȳ − y_0)/(ū − u_0) over whole periods follows (a symmetric one cannot give K).
/// The first output decides the start: high when y is below y_r.
///
/// Ports: y (plant output units) → u (controller units). RT-safe: wait-free after construction.

#include <cstdint>
#include <type_traits>

namespace pdr::control {

class RelayFeedback {
 public:
  struct Params {
    double u0 = 0.0;          ///< the relay's centre: the operating point's command
    double d_high = 1.0;      ///< > 0: u = u0 + d_high on the high side
    double d_low = 1.0;       ///< > 0: u = u0 − d_low on the low side
    double hysteresis = 0.0;  ///< ε >= 0, output units: above the noise (≈ 3σ) or it chatters
    double y_ref = 0.0;       ///< y_r, the output the cycle is centred on
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  /// @throws std::invalid_argument for non-finite values, d_high or d_low not > 0, ε < 0.
  static void validate(const Params& p);

  RelayFeedback() = default;
  /// Non-RT. @throws std::invalid_argument (see validate()).
  explicit RelayFeedback(const Params& params);

  /// New params (already validated) and a fresh start, as reset(). RT-safe: wait-free.
  void restart(const Params& params) noexcept {
    p_ = params;
    started_ = false;
    high_ = true;
    switches_ = 0;
  }
  /// u for the measured y. RT-safe: wait-free.
  double step(double y) noexcept;
  /// The relay forgets its side: the next step decides it from y. RT-safe: wait-free.
  void reset() noexcept { started_ = false; }
  bool high() const noexcept { return high_; }
  /// Switches so far (both directions). RT-safe: wait-free.
  std::uint64_t switches() const noexcept { return switches_; }
  const Params& params() const noexcept { return p_; }

 private:
  Params p_{};
  bool started_ = false;
  bool high_ = true;
  std::uint64_t switches_ = 0;
};

}  // namespace pdr::control
