#pragma once
/// @file
/// Encoder node TPDO1 (CANopen-style default: node 0x10 answers every SYNC on 0x190 = 0x180 + node):
///
///   byte 0..3  int32 LE  position, counts        (raw field; scale 1, offset 0)
///   byte 4..7  int32 LE  velocity, 1e-4 rad/s per count by default
///
/// An encoder without a speed object sends the position alone (`velocity_in_frame` false: a CiA 406
/// TPDO of 0x6004 only); the loop then differentiates it (control/speed_from_position.hpp).
///
/// Every id, offset, length, byte order and scale is configurable through EncoderLayout (the config
/// layer fills it from YAML). decode_encoder() is what the daemon runs on each received frame;
/// encode_encoder() is what the plant emulator sends. Both are pure: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>
#include <limits>

#include "can/signal_codec.hpp"

namespace pdr::can {

/// Where the encoder's two signals sit in its frame.
struct EncoderLayout {
  /// Position in counts. Its scale must be 1 and its offset 0 (position_counts is the raw field);
  /// min/max are in counts.
  SignalSpec position{.id = 0x190, .extended = false, .byte_offset = 0, .length_bytes = 4,
                      .byte_order = ByteOrder::Little, .is_signed = true, .scale = 1.0, .offset = 0.0,
                      .min = static_cast<double>(std::numeric_limits<std::int32_t>::min()),
                      .max = static_cast<double>(std::numeric_limits<std::int32_t>::max())};
  /// Angular velocity in rad/s (scale = rad/s per count).
  SignalSpec velocity{.id = 0x190, .extended = false, .byte_offset = 4, .length_bytes = 4,
                      .byte_order = ByteOrder::Little, .is_signed = true, .scale = 1e-4, .offset = 0.0,
                      .min = -100.0, .max = 100.0};
  /// DLC that encode_encoder() writes; must cover the signals in the frame and be <= 8.
  /// decode_encoder() accepts any DLC that covers them.
  std::uint8_t dlc = 8;
  /// False: the frame carries the position only; `velocity` is then not read, written or checked.
  bool velocity_in_frame = true;

  /// The frame's identifier. RT-safe: wait-free.
  constexpr CanId can_id() const noexcept { return position.can_id(); }
  /// The smallest DLC that covers the signals in the frame. RT-safe: wait-free.
  std::uint8_t covering_dlc() const noexcept;
};

/// One decoded encoder frame. The values are meaningful only when status is Ok (they are 0 otherwise).
struct [[nodiscard]] EncoderReading {
  CodecStatus status = CodecStatus::InvalidSpec;  ///< Ok, or why the frame was rejected
  std::int64_t position_counts = 0;               ///< raw position field, counts
  double velocity_rad_s = 0.0;                    ///< velocity, rad/s (physical units of layout.velocity);
                                                  ///< 0 without velocity_in_frame
};

/// Checks the layout: the signals in the frame valid (validate(SignalSpec)), same id and IDE flag,
/// no shared byte, position scale 1 and offset 0, and DLC between the covering DLC and 8.
/// RT-safe: wait-free.
[[nodiscard]] CodecStatus validate(const EncoderLayout& layout) noexcept;

/// Decodes a received frame. Rejects an invalid layout, a wrong id/IDE/RTR/ERR flag, a DLC that does
/// not cover the signals in the frame, and values outside their [min, max]; never reads at or past
/// the DLC.
/// RT-safe: wait-free.
EncoderReading decode_encoder(const can_frame& frame, const EncoderLayout& layout) noexcept;

/// Builds the encoder frame (emulator side): header from the layout, unused bytes zero (the velocity
/// is ignored without velocity_in_frame). `frame` is written only when the result is Ok;
/// out-of-range values are rejected, never clamped.
/// RT-safe: wait-free.
[[nodiscard]] CodecStatus encode_encoder(std::int64_t position_counts, double velocity_rad_s,
                                         const EncoderLayout& layout, can_frame& frame) noexcept;

}  // namespace pdr::can
