#pragma once
/// @file
/// CANopen-style SYNC: the daemon sends one every cycle (default id 0x080, DLC 0, no counter) and the
/// encoder node answers it with its TPDO. Pure functions: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>

#include "can/signal_codec.hpp"

namespace pdr::can {

/// The SYNC message.
struct SyncLayout {
  std::uint32_t id = 0x080;  ///< CAN identifier
  bool extended = false;     ///< IDE flag
  std::uint8_t dlc = 0;      ///< exact DLC (0: no SYNC counter); payload bytes are sent as zero

  /// The identifier as a CanId. RT-safe: wait-free.
  constexpr CanId can_id() const noexcept { return CanId{id, extended}; }
};

/// InvalidSpec for an id that does not fit its format or a DLC > 8; Ok otherwise. RT-safe: wait-free.
[[nodiscard]] CodecStatus validate(const SyncLayout& layout) noexcept;

/// Writes the SYNC frame (zero payload); `frame` is written only when the result is Ok.
/// RT-safe: wait-free.
[[nodiscard]] CodecStatus make_sync(const SyncLayout& layout, can_frame& frame) noexcept;

/// Ok when `frame` is exactly this SYNC: same id and IDE, no RTR/ERR flag, DLC equal to layout.dlc
/// (DlcTooShort when shorter, DlcInvalid when longer or > 8). RT-safe: wait-free.
[[nodiscard]] CodecStatus check_sync(const can_frame& frame, const SyncLayout& layout) noexcept;

/// check_sync(frame, layout) == Ok. RT-safe: wait-free.
inline bool is_sync(const can_frame& frame, const SyncLayout& layout) noexcept {
  return check_sync(frame, layout) == CodecStatus::Ok;
}

}  // namespace pdr::can
