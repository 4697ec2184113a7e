#pragma once
/// @file
/// CiA 301 network management and error control, at the byte level: the NMT command a master sends
/// (COB-ID 0x000, DLC 2: [command specifier, node id]), and the heartbeat a node produces
/// (COB-ID 0x700 + node id, DLC 1: [state]), of which the boot-up message is the special state 0x00
/// that a node sends once after initialisation (power-on, NMT reset node or reset communication).
///
///   state byte   0x00 boot-up   0x04 STOPPED   0x05 OPERATIONAL   0x7F PRE-OPERATIONAL
///
/// A node in PRE-OPERATIONAL serves SDO, SYNC, EMCY and heartbeat but sends and takes no PDO; only NMT
/// start makes it OPERATIONAL. Bit 7 of the state byte is the toggle bit of node guarding (an RTR on
/// 0x700 + id, legacy); a heartbeat has it 0, and decode_heartbeat() rejects a frame with it set.
/// The predefined connection set (CiA 301 §7.3.5) gives every node's default COB-IDs from its id.
/// Pure functions on `struct can_frame`: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>
#include <optional>

#include "can/signal_codec.hpp"

namespace pdr::canopen {

/// A CANopen node id: 1..127 (0 addresses every node in an NMT command and is no device).
using NodeId = std::uint8_t;
inline constexpr NodeId kMaxNodeId = 127;
/// True for 1..127. RT-safe: wait-free.
constexpr bool is_valid_node(unsigned id) noexcept { return id >= 1 && id <= kMaxNodeId; }

/// The predefined connection set: function code bases, COB-ID = base + node id.
inline constexpr std::uint32_t kNmtCobId = 0x000;
inline constexpr std::uint32_t kSyncCobId = 0x080;
inline constexpr std::uint32_t kEmcyBase = 0x080;       ///< EMCY 0x081..0x0FF
inline constexpr std::uint32_t kTpdoBase[4] = {0x180, 0x280, 0x380, 0x480};  ///< TPDO1..4, node → master
inline constexpr std::uint32_t kRpdoBase[4] = {0x200, 0x300, 0x400, 0x500};  ///< RPDO1..4, master → node
inline constexpr std::uint32_t kSdoResponseBase = 0x580;  ///< SDO server → client
inline constexpr std::uint32_t kSdoRequestBase = 0x600;   ///< SDO client → server
inline constexpr std::uint32_t kHeartbeatBase = 0x700;    ///< heartbeat, boot-up, node guarding

/// NMT command specifiers.
enum class NmtCommand : std::uint8_t {
  Start = 0x01,                ///< → OPERATIONAL
  Stop = 0x02,                 ///< → STOPPED
  EnterPreOperational = 0x80,  ///< → PRE-OPERATIONAL
  ResetNode = 0x81,            ///< application and communication reset → boot-up → PRE-OPERATIONAL
  ResetCommunication = 0x82,   ///< objects 0x1000..0x1FFF reset → boot-up → PRE-OPERATIONAL
};
/// "start", "stop", "enter pre-operational", "reset node", "reset communication". RT-safe: wait-free.
const char* to_string(NmtCommand c) noexcept;

/// A node's NMT state as its heartbeat reports it.
enum class NmtState : std::uint8_t {
  BootUp = 0x00,          ///< the boot-up message: the node has just (re)initialised
  Stopped = 0x04,
  Operational = 0x05,
  PreOperational = 0x7F,
};
/// "boot-up", "stopped", "operational", "pre-operational". RT-safe: wait-free.
const char* to_string(NmtState s) noexcept;

/// The NMT command frame for `node` (0: every node). RT-safe: wait-free.
can_frame make_nmt(NmtCommand command, std::uint8_t node) noexcept;
/// The heartbeat (or, with NmtState::BootUp, the boot-up message) of `node`. RT-safe: wait-free.
can_frame make_heartbeat(NodeId node, NmtState state) noexcept;

/// One decoded NMT command (the slave side: the emulator).
struct [[nodiscard]] NmtFrame {
  can::CodecStatus status = can::CodecStatus::InvalidSpec;  ///< Ok, or why it was rejected
  NmtCommand command = NmtCommand::Start;
  std::uint8_t node = 0;  ///< 0: every node
};
/// Decodes an NMT command: id 0x000, standard, no RTR/ERR, DLC exactly 2 (CiA 301; DlcTooShort /
/// DlcInvalid otherwise), a known command specifier (OutOfRange) and a node id 0..127 (OutOfRange).
/// RT-safe: wait-free.
NmtFrame decode_nmt(const can_frame& frame) noexcept;

/// One decoded heartbeat.
struct [[nodiscard]] HeartbeatFrame {
  can::CodecStatus status = can::CodecStatus::InvalidSpec;  ///< Ok, or why it was rejected
  NmtState state = NmtState::BootUp;
};
/// Decodes the heartbeat of `node`: id 0x700 + node, standard, no RTR (a node-guarding request) or
/// ERR flag, DLC exactly 1, a known state with bit 7 clear (OutOfRange otherwise). RT-safe: wait-free.
HeartbeatFrame decode_heartbeat(const can_frame& frame, NodeId node) noexcept;

/// The node whose error-control frame (0x701..0x77F, standard) this is; nullopt for any other.
/// RT-safe: wait-free.
std::optional<NodeId> heartbeat_node(const can_frame& frame) noexcept;

}  // namespace pdr::canopen
