#pragma once
/// @file
/// SpeedFromPosition: the measured output y (angular velocity) of an absolute encoder that has no
/// speed object, differentiated from its position (CiA 406 0x6004). Not a block of Fig. 2: it sits
/// in front of it, between the encoder and y, so its lag is part of the loop's dead time L.
///
///   position p(k) in counts, 0 <= p < R (R = total measuring range, 0x6002), resolution c counts
///   per turn (0x6001); a field of b bits read as signed is taken back to its unsigned value
///   p mod 2^b first (CiA 406's 0x6004 is UNSIGNED32: −1 in an int32 field is 2^32 − 1)
///
///   Δp(k) = (p(k) − p(k−n)) mod R, taken in [−R/2, R/2)             (the wrap of the counter)
///   v(k)  = 2π Δp(k) / (c · n·Ts)                                    backward difference over the n
///                                                                    samples since the last position
///   y(k)  = α_n y(k−n) + (1 − α_n) v(k),   α_n = e^{−n·Ts/T_f}       F(s) = 1/(T_f s + 1), exact for a
///                                                                    v held over the n samples (ZOH)
///
///   y/ω (z = e^{jωTs}, n = 1):  G(ω) = (1 − z⁻¹)/(jω Ts) · (1 − α)/(1 − α z⁻¹)
///   low-frequency lag (−arg G / ω as ω → 0): Ts/2 + α Ts/(1 − α)  (≈ T_f for T_f >> Ts; Ts/2 without
///   a filter)
///   quantization: one count is q = 2π/c rad; with independent rounding errors of q²/12 the
///   filtered speed's noise is  σ_y = q/√12 · (1 − α)/Ts · √(2/(1 + α))  rad/s rms (≈ q/(√12 T_f)).
///
/// Start and gaps: the first position after a reset (and one more than max_gap_samples after the
/// last) starts a warm-up of W = max(1, ⌈T_f/Ts⌉) samples (Status::Started, no speed); at its end
/// y starts from the mean speed over the warm-up, Σ Δp over W samples (its rounding error is
/// q/(W Ts), not the q/Ts of a single difference), and the filter runs from there. A speed beyond
/// ±max_speed_rad_s (a corrupt position, a preset written to 0x6003, a wrong R) is refused
/// (Status::Implausible, y and the filter unchanged) and the difference starts again from that
/// position, so a single glitch costs two samples and a preset one (within a warm-up: it restarts).
///
/// Ports: p (counts) and the sample index k → y (rad/s).

#include <complex>
#include <cstdint>
#include <type_traits>

namespace pdr::control {

class SpeedFromPosition {
 public:
  struct Params {
    std::uint32_t resolution = 0;          ///< c: counts per revolution (0x6001), >= 1
    std::uint64_t range_counts = 0;        ///< R: the position counts 0..R−1 and wraps (0x6002); 2..2^32
    double filter_time_constant_s = 0.0;   ///< T_f; 0: no filter (y = v)
    double max_speed_rad_s = 100.0;        ///< |v| above this: Implausible
    std::uint32_t max_gap_samples = 1;     ///< a position more samples than this after the last: Started
    double ts_s = 0.0;                     ///< sample time Ts (the loop's period)
    std::uint8_t field_bits = 32;          ///< b: the position field's width, 8, 16 or 32; R <= 2^b
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  enum class Status : std::uint8_t {
    Speed,        ///< y updated
    Started,      ///< the warm-up after a reset or a gap: no speed yet
    Implausible,  ///< |v| > max_speed_rad_s: refused, the difference starts again from this position
  };
  struct Result {
    Status status = Status::Started;
    double speed_rad_s = 0.0;  ///< Speed: y(k); Implausible: the refused difference quotient v(k)
  };

  /// @throws std::invalid_argument for a resolution of 0, R outside [2, 2^b], b not 8, 16 or 32,
  ///         T_f < 0 or not finite, max speed <= 0, max_gap_samples of 0, ts_s not > 0, or a max
  ///         speed at which a wrap of the counter could pass for a plausible speed (max speed ·
  ///         max gap · Ts ≥ R/2 counts).
  static void validate(const Params& p);

  SpeedFromPosition() = default;
  /// Non-RT. @throws std::invalid_argument (see validate()).
  explicit SpeedFromPosition(const Params& params);

  /// One position, sampled at sample k (strictly after the last one given; the grid index of the
  /// SYNC it answers, so that a skipped cycle is a longer interval). RT-safe: wait-free.
  Result step(std::int64_t position_counts, std::uint64_t sample) noexcept;
  /// Forgets the last position: the next one starts a warm-up. RT-safe: wait-free.
  void reset() noexcept { started_ = false; }
  /// W of the file comment. RT-safe: wait-free.
  std::uint64_t warmup_samples() const noexcept { return warmup_; }

  /// −arg G(ω)/ω as ω → 0: Ts/2 of the difference plus the filter's discrete lag α Ts/(1 − α). The
  /// dead time L of the model is to include it. Non-RT.
  double lag_s() const;
  /// σ_y of the file comment: the speed noise of the counts' rounding. Non-RT.
  double quantization_noise_rad_s() const;
  /// G(ω) of the file comment: y over the true speed for a position sampled every Ts. Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;
  const Params& params() const noexcept { return p_; }

 private:
  /// Δp(k) mod R in [−R/2, R/2) from the last position.
  std::int64_t difference(std::int64_t position) const noexcept;
  /// The difference starts at this position: a warm-up when `warm_up`, else the filter goes on.
  void restart(std::int64_t position, std::uint64_t sample, bool warm_up) noexcept;

  Params p_{};
  double rad_per_count_ = 0.0;
  std::uint64_t field_mask_ = 0;
  std::uint64_t warmup_ = 1;
  bool started_ = false;
  bool filtered_ = false;           ///< past the warm-up: y holds a speed and the filter runs from it
  std::int64_t last_position_ = 0;  ///< p mod 2^b of the last position
  std::uint64_t last_sample_ = 0;
  std::int64_t warm_counts_ = 0;    ///< Σ Δp since the warm-up's start
  std::uint64_t warm_start_ = 0;    ///< the sample it started at
  double y_ = 0.0;
};

}  // namespace pdr::control
