#include "can/sync_codec.hpp"

namespace pdr::can {

CodecStatus validate(const SyncLayout& layout) noexcept {
  if (!is_valid(layout.can_id()) || layout.dlc > CAN_MAX_DLEN) return CodecStatus::InvalidSpec;
  return CodecStatus::Ok;
}

CodecStatus make_sync(const SyncLayout& layout, can_frame& frame) noexcept {
  if (const CodecStatus s = validate(layout); s != CodecStatus::Ok) return s;
  can_frame f{};
  f.can_id = to_canid(layout.can_id());
  f.len = layout.dlc;
  frame = f;
  return CodecStatus::Ok;
}

CodecStatus check_sync(const can_frame& frame, const SyncLayout& layout) noexcept {
  if (const CodecStatus s = validate(layout); s != CodecStatus::Ok) return s;
  if (const CodecStatus s = check_header(frame, layout.can_id(), layout.dlc); s != CodecStatus::Ok) return s;
  if (frame.len != layout.dlc) return CodecStatus::DlcInvalid;
  return CodecStatus::Ok;
}

}  // namespace pdr::can
