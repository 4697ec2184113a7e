#pragma once
/// @file
/// CanId: an 11-bit (standard, SFF) or 29-bit (extended, EFF) CAN identifier, and the frame-header
/// predicates that the codecs, the filters and the transports share. Linux headers + std only.

#include <linux/can.h>

#include <cstdint>

namespace pdr::can {

/// A CAN identifier with its IDE bit: `extended == false` is an 11-bit id (<= 0x7FF), `true` a 29-bit
/// one (<= 0x1FFFFFFF). The flags of `can_frame::can_id` (EFF/RTR/ERR) are not part of `id`.
struct CanId {
  std::uint32_t id = 0;   ///< identifier, without flag bits
  bool extended = false;  ///< IDE bit: CAN_EFF_FLAG in `can_frame::can_id`

  friend constexpr bool operator==(const CanId&, const CanId&) = default;
};

/// True when `id.id` fits its format (11 or 29 bits). RT-safe: wait-free.
constexpr bool is_valid(CanId id) noexcept {
  return id.extended ? id.id <= CAN_EFF_MASK : id.id <= CAN_SFF_MASK;
}

/// The `can_id` word of a data frame with this identifier (CAN_EFF_FLAG set for extended ids).
/// RT-safe: wait-free.
constexpr canid_t to_canid(CanId id) noexcept {
  return id.extended ? (id.id & CAN_EFF_MASK) | CAN_EFF_FLAG : id.id & CAN_SFF_MASK;
}

/// True for a frame a CAN controller can put on the wire as given: payload length <= 8, and for a
/// standard data/RTR frame no identifier bits above bit 10 (a controller would silently drop them and
/// send a different id). Error frames (CAN_ERR_FLAG) carry an error class, not an id. RT-safe: wait-free.
constexpr bool is_well_formed(const can_frame& frame) noexcept {
  if (frame.len > CAN_MAX_DLEN) return false;
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG)) == 0 && (frame.can_id & CAN_EFF_MASK) > CAN_SFF_MASK) {
    return false;
  }
  return true;
}

}  // namespace pdr::can
