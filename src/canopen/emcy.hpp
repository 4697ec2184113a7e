#pragma once
/// @file
/// CiA 301 emergency (EMCY) messages: COB-ID 0x080 + node id, DLC 8:
///
///   byte 0..1  emergency error code (EEC), u16 little endian   (0x0000: error reset / no error)
///   byte 2     error register (a copy of the node's 0x1001)
///   byte 3..7  manufacturer-specific error code
///
/// A node sends one when an error occurs and, with EEC 0x0000, when its errors are gone. The EEC's
/// high byte names the class (CiA 301 Table 26: 0x21xx current on the device's input side, 0x81xx
/// CAN communication, 0x82xx protocol errors, …); eec_text() gives the specific codes CiA 301
/// defines, then the class. Pure functions on `struct can_frame`: RT-safe: wait-free.

#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "can/signal_codec.hpp"
#include "canopen/nmt.hpp"

namespace pdr::canopen {

/// Error register (0x1001) bits.
namespace error_register {
inline constexpr std::uint8_t kGeneric = 1U << 0;
inline constexpr std::uint8_t kCurrent = 1U << 1;
inline constexpr std::uint8_t kVoltage = 1U << 2;
inline constexpr std::uint8_t kTemperature = 1U << 3;
inline constexpr std::uint8_t kCommunication = 1U << 4;
inline constexpr std::uint8_t kDeviceProfile = 1U << 5;
inline constexpr std::uint8_t kManufacturer = 1U << 7;
}  // namespace error_register

/// One emergency message.
struct Emergency {
  std::uint16_t code = 0;                      ///< EEC
  std::uint8_t error_register = 0;             ///< 0x1001
  std::array<std::uint8_t, 5> manufacturer{};  ///< bytes 3..7
  friend constexpr bool operator==(const Emergency&, const Emergency&) = default;
};

/// One decoded EMCY frame.
struct [[nodiscard]] EmergencyFrame {
  /// Ok; WrongId (not 0x080 + node), WrongFormat, RemoteFrame, ErrorFrame; DlcTooShort / DlcInvalid
  /// (DLC ≠ 8: CiA 301 fixes it).
  can::CodecStatus status = can::CodecStatus::InvalidSpec;
  Emergency emcy{};
};

/// The EMCY frame of `node`. RT-safe: wait-free.
can_frame make_emcy(NodeId node, const Emergency& e) noexcept;
/// Decodes the EMCY frame of `node`. RT-safe: wait-free.
EmergencyFrame decode_emcy(const can_frame& frame, NodeId node) noexcept;
/// The node whose EMCY this is (0x081..0x0FF, standard, not RTR/ERR); nullopt for any other (0x080
/// is SYNC). RT-safe: wait-free.
std::optional<NodeId> emcy_node(const can_frame& frame) noexcept;

/// The code's meaning: a code CiA 301 defines by itself ("CAN overrun (objects lost)", "PDO not
/// processed due to length error", …), else its class ("current, device input side",
/// "device software", …, "device specific"). RT-safe: wait-free (string literals).
const char* eec_text(std::uint16_t code) noexcept;

/// The names of the error register's bits, comma-separated, into `out` (at most `size` - 1 chars,
/// NUL-terminated); "none" for 0. Returns `out`. RT-safe: wait-free.
const char* error_register_text(std::uint8_t reg, char* out, std::size_t size) noexcept;

}  // namespace pdr::canopen
