#pragma once
/// @file
/// Signal mapping between CAN payload bytes and physical values, on `struct can_frame` of
/// <linux/can.h>. A SignalSpec places one integer field in a frame:
///
///   id (11/29-bit) + IDE flag, byte offset, length 1/2/4 bytes, little/big endian, signed/unsigned,
///   decode:  value = raw · scale + offset
///   encode:  raw   = round((value − offset) / scale)          (round half away from zero)
///   accepted physical range [min, max] — checked on decode and on encode.
///
/// Nothing is clamped: a value outside [min, max], a raw value the field cannot hold, a frame with the
/// wrong id, IDE, RTR or ERR flag, or a DLC that does not cover the field is rejected with a distinct
/// CodecStatus, and no byte at or past the DLC is ever read. Every function here is noexcept, pure and
/// allocation-free: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>

#include "can/can_id.hpp"

namespace pdr::can {

/// Byte order of a multi-byte field.
enum class ByteOrder : std::uint8_t {
  Little,  ///< least significant byte first (CANopen, the default)
  Big,     ///< most significant byte first (Motorola)
};

/// Result of every codec function. `Ok` is the only success.
enum class [[nodiscard]] CodecStatus : std::uint8_t {
  Ok = 0,
  WrongId,        ///< identifier differs from the spec (all 29 id bits compared, also for 11-bit ids)
  WrongFormat,    ///< IDE bit differs: standard frame where extended expected, or the reverse
  RemoteFrame,    ///< CAN_RTR_FLAG set: a remote request carries no data
  ErrorFrame,     ///< CAN_ERR_FLAG set: an error message frame, not data
  NotErrorFrame,  ///< decode_error_frame() given a frame without CAN_ERR_FLAG
  DlcTooShort,    ///< DLC does not cover byte_offset + length_bytes of every signal of the frame
  DlcInvalid,     ///< DLC > 8, or not the exact DLC a fixed-length message (SYNC) requires
  OutOfRange,     ///< physical value outside [min, max] (decoded from the frame, or given to encode)
  NotFinite,      ///< encode given NaN or ±inf
  RawOverflow,    ///< raw value does not fit the field (e.g. encode_raw() of 70000 into int16)
  InvalidSpec,    ///< the spec/layout itself is invalid (see validate())
};

/// Enumerator name, for logs and test messages. RT-safe: wait-free (returns a string literal).
const char* to_string(CodecStatus status) noexcept;

/// One integer field of a CAN frame and its physical interpretation.
struct SignalSpec {
  std::uint32_t id = 0;                      ///< CAN identifier (11 bits, or 29 with `extended`)
  bool extended = false;                     ///< IDE flag: 29-bit identifier
  std::uint8_t byte_offset = 0;              ///< first payload byte of the field, 0..7
  std::uint8_t length_bytes = 1;             ///< 1, 2 or 4
  ByteOrder byte_order = ByteOrder::Little;  ///< byte order of the field
  bool is_signed = false;                    ///< two's complement field
  double scale = 1.0;                        ///< physical units per raw count; finite, != 0
  double offset = 0.0;                       ///< physical value at raw 0; finite
  double min = 0.0;                          ///< smallest accepted physical value; finite
  double max = 0.0;                          ///< largest accepted physical value; finite, >= min

  /// The identifier as a CanId. RT-safe: wait-free.
  constexpr CanId can_id() const noexcept { return CanId{id, extended}; }
  /// One past the last payload byte of the field: the smallest DLC that covers it. RT-safe: wait-free.
  constexpr std::uint8_t end_byte() const noexcept {
    return static_cast<std::uint8_t>(byte_offset + length_bytes);
  }
};

/// Checks a spec: valid id for its format, length 1/2/4, byte_offset + length <= 8, finite scale != 0,
/// finite offset, finite min <= max, and both min and max encodable in the field (else
/// `InvalidSpec`). The config layer calls this at startup; the codecs call it again on every frame
/// (a few comparisons). RT-safe: wait-free.
[[nodiscard]] CodecStatus validate(const SignalSpec& spec) noexcept;

/// Checks a frame header against an expected message: not an error frame (`ErrorFrame`), not a remote
/// request (`RemoteFrame`), IDE bit (`WrongFormat`), identifier (`WrongId`), DLC <= 8 (`DlcInvalid`)
/// and DLC >= required_dlc (`DlcTooShort`), in that order. RT-safe: wait-free.
[[nodiscard]] CodecStatus check_header(const can_frame& frame, CanId expected, std::uint8_t required_dlc) noexcept;

/// Reads the raw field (sign-extended when `is_signed`) after validate(spec) and check_header(frame,
/// spec.can_id(), spec.end_byte()); `raw` is written only on `Ok`. No range check on the physical
/// value. RT-safe: wait-free.
[[nodiscard]] CodecStatus decode_raw(const can_frame& frame, const SignalSpec& spec, std::int64_t& raw) noexcept;

/// value = raw · scale + offset, after the checks of decode_raw() and the physical range check
/// (`OutOfRange`); `value` is written only on `Ok`. RT-safe: wait-free.
[[nodiscard]] CodecStatus decode_signal(const can_frame& frame, const SignalSpec& spec, double& value) noexcept;

/// Writes round((value − offset)/scale) into the field's bytes of `frame.data`; the header (id, DLC)
/// and the other bytes are untouched, and nothing is written unless the result is `Ok`. Rejects
/// NaN/inf (`NotFinite`), value outside [min, max] (`OutOfRange`, never clamped) and a raw value the
/// field cannot hold (`RawOverflow`). RT-safe: wait-free.
[[nodiscard]] CodecStatus encode_signal(double value, const SignalSpec& spec, can_frame& frame) noexcept;

/// Writes a raw value into the field's bytes, after checking that the field can hold it
/// (`RawOverflow`) and that its physical value raw · scale + offset lies in [min, max]
/// (`OutOfRange`); nothing is written unless the result is `Ok`. RT-safe: wait-free.
[[nodiscard]] CodecStatus encode_raw(std::int64_t raw, const SignalSpec& spec, can_frame& frame) noexcept;

/// True when the two fields share no payload byte. RT-safe: wait-free.
constexpr bool disjoint(const SignalSpec& a, const SignalSpec& b) noexcept {
  return a.end_byte() <= b.byte_offset || b.end_byte() <= a.byte_offset;
}

}  // namespace pdr::can
