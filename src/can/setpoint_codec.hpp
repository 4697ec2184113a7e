#pragma once
/// @file
/// Cell PLC set-point PDO (pdrd consumes it as one of its RPDOs; the cell's PLC program fixes its id,
/// so the config names it, there is no default id):
///
///   byte 0..3  int32 LE  speed set-point r*, 1e-4 rad/s per count, [-100, 100] rad/s by default
///   optional   command word (uint8 or uint16 at a configured byte): bit `enable_bit` = the PLC's
///              enable (0: the valve gets the safe command, as an operator `disable`)
///
/// Every offset, length, byte order, scale and range is configurable (SetpointLayout). The daemon
/// runs decode_setpoint() on each frame of that id: anything it rejects is counted by CodecStatus,
/// as the encoder's; a value outside [min, max] is OutOfRange, never clamped. encode_setpoint() is
/// the PLC side (tests, the plant emulator's PLC mode). Pure: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>

#include "can/signal_codec.hpp"

namespace pdr::can {

struct SetpointLayout {
  /// The speed set-point, plant-output units (rad/s for the manipulator).
  SignalSpec value{.id = 0x211, .extended = false, .byte_offset = 0, .length_bytes = 4,
                   .byte_order = ByteOrder::Little, .is_signed = true, .scale = 1e-4, .offset = 0.0,
                   .min = -100.0, .max = 100.0};
  /// The PLC's command word; used only when `has_command`. Scale 1, offset 0, unsigned.
  bool has_command = false;
  SignalSpec command{.id = 0x211, .extended = false, .byte_offset = 4, .length_bytes = 1,
                     .byte_order = ByteOrder::Little, .is_signed = false, .scale = 1.0, .offset = 0.0,
                     .min = 0.0, .max = 255.0};
  /// Bit of the command word that enables the axis, 0 .. 8·length_bytes - 1.
  std::uint8_t enable_bit = 0;
  /// DLC that encode_setpoint() writes; covers the signals, <= 8. decode accepts any covering DLC.
  std::uint8_t dlc = 4;
};

/// One decoded set-point frame; the values are meaningful only when status is Ok.
struct [[nodiscard]] SetpointReading {
  CodecStatus status = CodecStatus::InvalidSpec;
  double value = 0.0;   ///< r*, plant-output units
  bool enable = true;   ///< the PLC's enable bit (true when the layout has no command word)
};

/// Checks the layout: signals valid, one id and IDE flag, no shared byte, the command word unsigned
/// with scale 1 and offset 0 and the enable bit inside it, DLC between the covering DLC and 8.
/// RT-safe: wait-free.
[[nodiscard]] CodecStatus validate(const SetpointLayout& layout) noexcept;

/// Decodes a received frame: wrong id/IDE/RTR/ERR flag, a DLC that does not cover the signals, a
/// value outside [min, max] are rejected with their status; never reads at or past the DLC.
/// RT-safe: wait-free.
SetpointReading decode_setpoint(const can_frame& frame, const SetpointLayout& layout) noexcept;

/// Builds the frame (PLC side); written only when Ok; out-of-range values rejected, never clamped.
/// RT-safe: wait-free.
[[nodiscard]] CodecStatus encode_setpoint(double value, bool enable, const SetpointLayout& layout,
                                          can_frame& frame) noexcept;

}  // namespace pdr::can
