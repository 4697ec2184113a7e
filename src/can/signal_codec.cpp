#include "can/signal_codec.hpp"

#include <cmath>

#include "can/detail/signal_bits.hpp"

namespace pdr::can {

const char* to_string(CodecStatus status) noexcept {
  switch (status) {
    case CodecStatus::Ok: return "Ok";
    case CodecStatus::WrongId: return "WrongId";
    case CodecStatus::WrongFormat: return "WrongFormat";
    case CodecStatus::RemoteFrame: return "RemoteFrame";
    case CodecStatus::ErrorFrame: return "ErrorFrame";
    case CodecStatus::NotErrorFrame: return "NotErrorFrame";
    case CodecStatus::DlcTooShort: return "DlcTooShort";
    case CodecStatus::DlcInvalid: return "DlcInvalid";
    case CodecStatus::OutOfRange: return "OutOfRange";
    case CodecStatus::NotFinite: return "NotFinite";
    case CodecStatus::RawOverflow: return "RawOverflow";
    case CodecStatus::InvalidSpec: return "InvalidSpec";
  }
  return "Unknown";
}

CodecStatus validate(const SignalSpec& spec) noexcept {
  if (!is_valid(spec.can_id())) return CodecStatus::InvalidSpec;
  if (spec.length_bytes != 1 && spec.length_bytes != 2 && spec.length_bytes != 4) return CodecStatus::InvalidSpec;
  if (spec.byte_offset > CAN_MAX_DLEN || spec.end_byte() > CAN_MAX_DLEN) return CodecStatus::InvalidSpec;
  if (!std::isfinite(spec.scale) || spec.scale == 0.0 || !std::isfinite(spec.offset)) return CodecStatus::InvalidSpec;
  if (!std::isfinite(spec.min) || !std::isfinite(spec.max) || spec.min > spec.max) return CodecStatus::InvalidSpec;
  // A range the field cannot represent is a configuration error, not something to find out in a cycle.
  std::int64_t raw = 0;
  if (!detail::to_raw(spec, spec.min, raw) || !detail::to_raw(spec, spec.max, raw)) return CodecStatus::InvalidSpec;
  return CodecStatus::Ok;
}

CodecStatus check_header(const can_frame& frame, CanId expected, std::uint8_t required_dlc) noexcept {
  if ((frame.can_id & CAN_ERR_FLAG) != 0) return CodecStatus::ErrorFrame;
  if ((frame.can_id & CAN_RTR_FLAG) != 0) return CodecStatus::RemoteFrame;
  const bool extended = (frame.can_id & CAN_EFF_FLAG) != 0;
  if (extended != expected.extended) return CodecStatus::WrongFormat;
  // All 29 bits are compared even for a standard frame, so a malformed 0x990 never passes as 0x190.
  if ((frame.can_id & CAN_EFF_MASK) != expected.id) return CodecStatus::WrongId;
  if (frame.len > CAN_MAX_DLEN) return CodecStatus::DlcInvalid;
  if (frame.len < required_dlc) return CodecStatus::DlcTooShort;
  return CodecStatus::Ok;
}

CodecStatus decode_raw(const can_frame& frame, const SignalSpec& spec, std::int64_t& raw) noexcept {
  if (const CodecStatus s = validate(spec); s != CodecStatus::Ok) return s;
  if (const CodecStatus s = check_header(frame, spec.can_id(), spec.end_byte()); s != CodecStatus::Ok) return s;
  raw = detail::extract(frame.data, spec);
  return CodecStatus::Ok;
}

CodecStatus decode_signal(const can_frame& frame, const SignalSpec& spec, double& value) noexcept {
  std::int64_t raw = 0;
  if (const CodecStatus s = decode_raw(frame, spec, raw); s != CodecStatus::Ok) return s;
  const double v = detail::physical(spec, raw);
  if (!detail::in_range(spec, v)) return CodecStatus::OutOfRange;
  value = v;
  return CodecStatus::Ok;
}

CodecStatus encode_signal(double value, const SignalSpec& spec, can_frame& frame) noexcept {
  if (const CodecStatus s = validate(spec); s != CodecStatus::Ok) return s;
  if (!std::isfinite(value)) return CodecStatus::NotFinite;
  if (!detail::in_range(spec, value)) return CodecStatus::OutOfRange;
  std::int64_t raw = 0;
  if (!detail::to_raw(spec, value, raw)) return CodecStatus::RawOverflow;
  detail::insert(frame.data, spec, raw);
  return CodecStatus::Ok;
}

CodecStatus encode_raw(std::int64_t raw, const SignalSpec& spec, can_frame& frame) noexcept {
  if (const CodecStatus s = validate(spec); s != CodecStatus::Ok) return s;
  const detail::RawBounds b = detail::raw_bounds(spec);
  const auto r = static_cast<double>(raw);
  if (!(r >= b.lo && r <= b.hi)) return CodecStatus::RawOverflow;
  if (!detail::in_range(spec, detail::physical(spec, raw))) return CodecStatus::OutOfRange;
  detail::insert(frame.data, spec, raw);
  return CodecStatus::Ok;
}

}  // namespace pdr::can
