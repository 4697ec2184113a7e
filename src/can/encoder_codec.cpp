#include "can/encoder_codec.hpp"

#include <cmath>

#include "can/detail/signal_bits.hpp"

namespace pdr::can {

std::uint8_t EncoderLayout::covering_dlc() const noexcept {
  return velocity_in_frame ? detail::covering_dlc(position, velocity) : position.end_byte();
}

CodecStatus validate(const EncoderLayout& layout) noexcept {
  if (const CodecStatus s = validate(layout.position); s != CodecStatus::Ok) return s;
  if (layout.velocity_in_frame) {
    if (const CodecStatus s = validate(layout.velocity); s != CodecStatus::Ok) return s;
    if (layout.position.can_id() != layout.velocity.can_id()) return CodecStatus::InvalidSpec;
    if (!disjoint(layout.position, layout.velocity)) return CodecStatus::InvalidSpec;
  }
  if (layout.position.scale != 1.0 || layout.position.offset != 0.0) return CodecStatus::InvalidSpec;
  if (layout.dlc < layout.covering_dlc() || layout.dlc > CAN_MAX_DLEN) return CodecStatus::InvalidSpec;
  return CodecStatus::Ok;
}

EncoderReading decode_encoder(const can_frame& frame, const EncoderLayout& layout) noexcept {
  EncoderReading r{};
  if (r.status = validate(layout); r.status != CodecStatus::Ok) return r;
  // The whole frame is checked before any byte is read: a DLC that covers position but not velocity
  // rejects the frame rather than delivering half of it.
  if (r.status = check_header(frame, layout.can_id(), layout.covering_dlc()); r.status != CodecStatus::Ok) return r;
  const std::int64_t position = detail::extract(frame.data, layout.position);
  const double velocity =
      layout.velocity_in_frame ? detail::physical(layout.velocity, detail::extract(frame.data, layout.velocity)) : 0.0;
  if (!detail::in_range(layout.position, static_cast<double>(position)) ||
      (layout.velocity_in_frame && !detail::in_range(layout.velocity, velocity))) {
    r.status = CodecStatus::OutOfRange;
    return r;
  }
  r.position_counts = position;
  r.velocity_rad_s = velocity;
  return r;
}

CodecStatus encode_encoder(std::int64_t position_counts, double velocity_rad_s, const EncoderLayout& layout,
                           can_frame& frame) noexcept {
  if (const CodecStatus s = validate(layout); s != CodecStatus::Ok) return s;
  can_frame f{};
  f.can_id = to_canid(layout.position.can_id());
  f.len = layout.dlc;
  if (const CodecStatus s = encode_raw(position_counts, layout.position, f); s != CodecStatus::Ok) return s;
  if (layout.velocity_in_frame)
    if (const CodecStatus s = encode_signal(velocity_rad_s, layout.velocity, f); s != CodecStatus::Ok) return s;
  frame = f;
  return CodecStatus::Ok;
}

}  // namespace pdr::can
