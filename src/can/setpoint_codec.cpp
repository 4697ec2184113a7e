#include "can/setpoint_codec.hpp"

#include "can/detail/signal_bits.hpp"

namespace pdr::can {

namespace {

std::uint8_t covering(const SetpointLayout& l) noexcept {
  return l.has_command ? detail::covering_dlc(l.value, l.command) : l.value.end_byte();
}

}  // namespace

CodecStatus validate(const SetpointLayout& layout) noexcept {
  if (const CodecStatus s = validate(layout.value); s != CodecStatus::Ok) return s;
  if (layout.has_command) {
    const SignalSpec& c = layout.command;
    if (const CodecStatus s = validate(c); s != CodecStatus::Ok) return s;
    if (c.can_id() != layout.value.can_id() || !disjoint(c, layout.value)) return CodecStatus::InvalidSpec;
    if (c.is_signed || c.scale != 1.0 || c.offset != 0.0) return CodecStatus::InvalidSpec;
    if (layout.enable_bit >= 8 * c.length_bytes) return CodecStatus::InvalidSpec;
  }
  if (layout.dlc < covering(layout) || layout.dlc > CAN_MAX_DLEN) return CodecStatus::InvalidSpec;
  return CodecStatus::Ok;
}

SetpointReading decode_setpoint(const can_frame& frame, const SetpointLayout& layout) noexcept {
  SetpointReading r{};
  if (r.status = validate(layout); r.status != CodecStatus::Ok) return r;
  if (r.status = check_header(frame, layout.value.can_id(), covering(layout)); r.status != CodecStatus::Ok) return r;
  const double value = detail::physical(layout.value, detail::extract(frame.data, layout.value));
  if (!detail::in_range(layout.value, value)) {
    r.status = CodecStatus::OutOfRange;
    return r;
  }
  bool enable = true;
  if (layout.has_command) {
    const std::int64_t word = detail::extract(frame.data, layout.command);
    enable = ((word >> layout.enable_bit) & 1) != 0;
  }
  r.value = value;
  r.enable = enable;
  return r;
}

CodecStatus encode_setpoint(double value, bool enable, const SetpointLayout& layout, can_frame& frame) noexcept {
  if (const CodecStatus s = validate(layout); s != CodecStatus::Ok) return s;
  can_frame f{};
  f.can_id = to_canid(layout.value.can_id());
  f.len = layout.dlc;
  if (const CodecStatus s = encode_signal(value, layout.value, f); s != CodecStatus::Ok) return s;
  if (layout.has_command && enable) {
    if (const CodecStatus s = encode_raw(std::int64_t{1} << layout.enable_bit, layout.command, f); s != CodecStatus::Ok)
      return s;
  }
  frame = f;
  return CodecStatus::Ok;
}

}  // namespace pdr::can
