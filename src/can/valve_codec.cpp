#include "can/valve_codec.hpp"

#include "can/detail/signal_bits.hpp"

namespace pdr::can {

CodecStatus validate(const ValveLayout& layout) noexcept {
  if (const CodecStatus s = validate(layout.control_word); s != CodecStatus::Ok) return s;
  if (const CodecStatus s = validate(layout.spool); s != CodecStatus::Ok) return s;
  if (layout.control_word.can_id() != layout.spool.can_id()) return CodecStatus::InvalidSpec;
  if (!disjoint(layout.control_word, layout.spool)) return CodecStatus::InvalidSpec;
  const SignalSpec& cw = layout.control_word;
  if (cw.scale != 1.0 || cw.offset != 0.0 || cw.min < 0.0 || cw.max > 65535.0) return CodecStatus::InvalidSpec;
  if (layout.dlc < detail::covering_dlc(layout.control_word, layout.spool) || layout.dlc > CAN_MAX_DLEN) {
    return CodecStatus::InvalidSpec;
  }
  return CodecStatus::Ok;
}

CodecStatus encode_valve(double spool_percent, std::uint16_t control_word, const ValveLayout& layout,
                         can_frame& frame) noexcept {
  if (const CodecStatus s = validate(layout); s != CodecStatus::Ok) return s;
  can_frame f{};
  f.can_id = to_canid(layout.spool.can_id());
  f.len = layout.dlc;
  if (const CodecStatus s = encode_raw(control_word, layout.control_word, f); s != CodecStatus::Ok) {
    // A control word outside the configured range is a command the node must not see.
    return s == CodecStatus::RawOverflow ? CodecStatus::OutOfRange : s;
  }
  if (const CodecStatus s = encode_signal(spool_percent, layout.spool, f); s != CodecStatus::Ok) return s;
  frame = f;
  return CodecStatus::Ok;
}

ValveCommand decode_valve(const can_frame& frame, const ValveLayout& layout) noexcept {
  ValveCommand c{};
  if (c.status = validate(layout); c.status != CodecStatus::Ok) return c;
  const std::uint8_t dlc = detail::covering_dlc(layout.control_word, layout.spool);
  if (c.status = check_header(frame, layout.spool.can_id(), dlc); c.status != CodecStatus::Ok) return c;
  const std::int64_t cw = detail::extract(frame.data, layout.control_word);
  const double spool = detail::physical(layout.spool, detail::extract(frame.data, layout.spool));
  if (!detail::in_range(layout.control_word, static_cast<double>(cw)) || !detail::in_range(layout.spool, spool)) {
    c.status = CodecStatus::OutOfRange;
    return c;
  }
  c.control_word = static_cast<std::uint16_t>(cw);
  c.spool_percent = spool;
  return c;
}

}  // namespace pdr::can
