#pragma once
/// @file
/// Bus load: what the periodic frames of a configuration take of the bus, in the worst case, and the
/// bitrate to judge it against (bus.bitrate_bps, or the interface's own from the kernel).
///
/// A classic CAN data frame of n payload bytes is, with the most stuff bits the protocol allows and
/// the 3-bit interframe space (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
/// schedulability analysis: refuted, revisited and revised", Real-Time Systems 35, 2007, eq. (1)):
///
///   standard (11-bit id):  47 + 8n + floor((34 + 8n − 1) / 4) bits     (n = 8: 135 bits)
///   extended (29-bit id):  67 + 8n + floor((54 + 8n − 1) / 4) bits     (n = 8: 160 bits)
///
/// The load is Σ bits × frames per second; sporadic traffic (SDO, NMT, EMCY) is not periodic and is
/// not counted. Non-RT.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace pdr::can {

/// Worst-case bits on the wire of one classic data frame (with the interframe space).
constexpr unsigned worst_case_frame_bits(unsigned dlc, bool extended) noexcept {
  const unsigned g = extended ? 54 : 34;
  return g + 8 * dlc + 13 + (g + 8 * dlc - 1) / 4;
}

/// One periodic message.
struct PeriodicFrame {
  std::string name;        ///< "SYNC", "encoder TPDO", "heartbeat of node 16", …
  unsigned dlc = 0;
  bool extended = false;
  double per_s = 0.0;      ///< frames per second
  double bits_per_s() const noexcept { return per_s * worst_case_frame_bits(dlc, extended); }
};

/// The verdict at --check and start.
struct BusLoad {
  enum class Level : std::uint8_t { Ok, Warning, Refused, Unknown };
  static constexpr double kWarnAbove = 0.5;    ///< a warning above 50 % of the bitrate
  static constexpr double kRefuseAbove = 0.9;  ///< a refusal above 90 %
  double bits_per_s = 0.0;
  std::optional<std::uint32_t> bitrate_bps;    ///< nullopt: not known (vcan, UDP without bus.bitrate_bps)
  std::string bitrate_from;                    ///< "bus.bitrate_bps", "the interface can0", or why unknown
  Level level = Level::Unknown;
  /// One line: "bus load 51.2 kbit/s worst case (SYNC 35 kbit/s, …) = 10.2 % of 500 kbit/s (the
  /// interface can0)"; with Warning/Refused what the thresholds are.
  std::string text() const;
};

/// Judges `frames` against `bitrate_bps` (nullopt: Unknown). Non-RT.
BusLoad judge_bus_load(const std::vector<PeriodicFrame>& frames, std::optional<std::uint32_t> bitrate_bps,
                       std::string bitrate_from);

/// The nominal bitrate of a CAN interface as the kernel knows it (netlink RTM_GETLINK:
/// IFLA_LINKINFO → IFLA_INFO_DATA → IFLA_CAN_BITTIMING); nullopt when the interface is absent, not
/// CAN, or has no bit timing (vcan). Non-RT (a netlink socket).
std::optional<std::uint32_t> interface_bitrate(const std::string& interface);

/// The bitrate in one RTM_NEWLINK message (the reply interface_bitrate() parses); nullopt without
/// one. Bounds-checked against `message`'s size at every attribute. Non-RT.
std::optional<std::uint32_t> bitrate_of_link_message(std::span<const std::uint8_t> message);

}  // namespace pdr::can
