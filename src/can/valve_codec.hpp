#pragma once
/// @file
/// Proportional valve node RPDO1 (CANopen-style default: node 0x20 takes RPDO1 on 0x220 = 0x200 + node):
///
///   byte 0..1  uint16 LE  control word (bit field; scale 1, offset 0)
///   byte 2..3  int16  LE  spool set-point, ±16384 = ±100 %  (scale 100/16384 % per count)
///
/// All ids, offsets and scales are configurable through ValveLayout. encode_valve() is what the daemon
/// sends every cycle; decode_valve() is what the plant emulator runs. A set-point outside
/// [spool.min, spool.max] (±100 % by default) is rejected with OutOfRange, never clamped: the caller's
/// saturation block owns limiting. Pure functions: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>

#include "can/signal_codec.hpp"

namespace pdr::can {

/// Where the valve's two signals sit in its frame.
struct ValveLayout {
  /// Control word; scale must be 1 and offset 0, and the range within [0, 65535].
  SignalSpec control_word{.id = 0x220, .extended = false, .byte_offset = 0, .length_bytes = 2,
                          .byte_order = ByteOrder::Little, .is_signed = false, .scale = 1.0, .offset = 0.0,
                          .min = 0.0, .max = 65535.0};
  /// Spool set-point in percent of full stroke.
  SignalSpec spool{.id = 0x220, .extended = false, .byte_offset = 2, .length_bytes = 2,
                   .byte_order = ByteOrder::Little, .is_signed = true, .scale = 100.0 / 16384.0, .offset = 0.0,
                   .min = -100.0, .max = 100.0};
  /// DLC that encode_valve() writes; must cover both signals and be <= 8.
  std::uint8_t dlc = 4;
};

/// One decoded valve command. The values are meaningful only when status is Ok (0 otherwise).
struct [[nodiscard]] ValveCommand {
  CodecStatus status = CodecStatus::InvalidSpec;  ///< Ok, or why the frame was rejected
  std::uint16_t control_word = 0;                 ///< control word bits
  double spool_percent = 0.0;                     ///< spool set-point, % of full stroke
};

/// Checks the layout: both signals valid, same id and IDE flag, no shared byte, control word scale 1,
/// offset 0 and range within [0, 65535], DLC between the covering DLC and 8. RT-safe: wait-free.
[[nodiscard]] CodecStatus validate(const ValveLayout& layout) noexcept;

/// Builds the valve frame: header from the layout, unused bytes zero. `frame` is written only when the
/// result is Ok. Rejects NaN/inf (NotFinite) and a set-point or control word outside its range
/// (OutOfRange). RT-safe: wait-free.
[[nodiscard]] CodecStatus encode_valve(double spool_percent, std::uint16_t control_word, const ValveLayout& layout,
                                       can_frame& frame) noexcept;

/// Decodes a valve frame (emulator side). Rejects an invalid layout, a wrong id/IDE/RTR/ERR flag, a DLC
/// that does not cover both signals, and values outside their range (a raw spool of 16385 is
/// OutOfRange). Never reads at or past the DLC. RT-safe: wait-free.
ValveCommand decode_valve(const can_frame& frame, const ValveLayout& layout) noexcept;

}  // namespace pdr::can
